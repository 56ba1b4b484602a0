#pragma once
// Sizes and field positions of Ouster packets, per profile: the one table every decoder step reads.
#include <cstddef>
#include <cstdint>

#include "ouster/metadata.hpp"

namespace hisc::ouster {

// A pixel field: (little-endian word at `offset` & mask) >> shift, shifted left when shift < 0.
struct FieldSpec {
  int offset = 0;
  uint64_t mask = 0;  // 0: the profile has no such field
  int shift = 0;
  int bytes = 0;      // bytes the mask reaches, so a read never runs past the pixel
  bool present() const { return mask != 0; }
};

struct ProfileLayout {
  int packet_header = 0;
  int column_header = 0;
  int pixel_size = 0;
  int column_footer = 0;
  int packet_footer = 0;
  FieldSpec range, range2, reflectivity, signal, near_ir;
};

const ProfileLayout& profile_layout(LidarProfile profile);

constexpr int kHeaderSize = 32;  // the packet header of every non-LEGACY packet
constexpr int kFooterSize = 32;
constexpr uint16_t kPacketTypeLidar = 1;
constexpr uint16_t kPacketTypeImu = 2;

// Column header: u64 timestamp, u16 measurement_id, u16 status (LEGACY: u16 frame_id there, a u32 status
// in the last 4 bytes of the column).
constexpr int kColumnTimestamp = 0, kColumnMeasurementId = 8, kColumnStatus = 10, kLegacyColumnFrameId = 10;

// LEGACY IMU packet: u64 sys_ts, accel_ts, gyro_ts; f32 accel xyz (g); f32 gyro xyz (deg/s).
constexpr size_t kLegacyImuPacketSize = 48;
constexpr int kLegacyImuGyroTs = 16, kLegacyImuAccel = 24, kLegacyImuGyro = 36;

// ACCEL32_GYRO32_NMEA: header, NMEA block, then records of u64 ts, u16 measurement_id, u16 status,
// f32 accel xyz (m/s^2), f32 gyro xyz (rad/s).
constexpr int kImuNmeaBlock = 100;
constexpr int kImuRecordSize = 36;
constexpr int kImuRecordTs = 0, kImuRecordStatus = 10, kImuRecordAccel = 12, kImuRecordGyro = 24;

size_t lidar_packet_size(const DataFormat& format);  // 0 when the lidar is OFF
size_t imu_packet_size(const DataFormat& format);    // 0 when the IMU is OFF

struct PacketFormat {
  LidarProfile lidar_profile = LidarProfile::LEGACY;
  ImuProfile imu_profile = ImuProfile::LEGACY;
  HeaderType header = HeaderType::STANDARD;  // FUSA only for a FUSA header_type and a non-LEGACY profile
  ProfileLayout layout;
  int columns_per_frame = 0, pixels_per_column = 0, columns_per_packet = 0;
  ColumnWindow column_window;
  size_t column_size = 0;
  size_t lidar_packet_size = 0;
  size_t imu_packet_size = 0;
  int imu_measurements_per_packet = 0;
  uint32_t max_frame_id = 0xFFFF;
  bool lidar_crc = false, imu_crc = false;  // whether each stream's packets carry a CRC-64 to check
  bool lidar_has_header() const { return lidar_profile != LidarProfile::LEGACY; }
  bool imu_has_header() const { return imu_profile == ImuProfile::ACCEL32_GYRO32_NMEA; }
};

PacketFormat make_packet_format(const SensorInfo& info);

// Packet header fields (non-LEGACY packets only).
uint16_t header_packet_type(HeaderType header, const uint8_t* packet);
uint32_t header_frame_id(HeaderType header, const uint8_t* packet);
uint32_t header_init_id(HeaderType header, const uint8_t* packet);
uint64_t header_serial(HeaderType header, const uint8_t* packet);

// The frame id of a lidar packet; LEGACY keeps it in the first column header.
uint32_t lidar_frame_id(const PacketFormat& format, const uint8_t* packet);

// other - current, wrapped into [-max/2, max/2] so ids compare across the wrap.
int64_t frame_id_diff(const PacketFormat& format, uint32_t current, uint32_t other);

uint64_t read_field(const FieldSpec& field, const uint8_t* pixel);

}  // namespace hisc::ouster
