#include "ouster/packet_format.hpp"

#include <cstring>

#include "io/bytes.hpp"
#include "ouster/crc64.hpp"

namespace hisc::ouster {

namespace {

using io::read_le;

// A field of `bits` bits from bit `start` of the pixel, scaled up by 2^upshift (the 8 mm units of RNG15).
constexpr FieldSpec bits(int start, int size, int upshift = 0) {
  const int offset = start / 8, low = start % 8;
  return {offset, ((uint64_t(1) << size) - 1) << low, low - upshift, (low + size + 7) / 8};
}

ProfileLayout standard(int pixel_size) { return {kHeaderSize, 12, pixel_size, 0, kFooterSize, {}, {}, {}, {}, {}}; }

ProfileLayout make_layout(LidarProfile profile) {
  using P = LidarProfile;
  ProfileLayout l;
  switch (profile) {
    case P::LEGACY:
      l = {0, 16, 12, 4, 0, {}, {}, {}, {}, {}};
      l.range = bits(0, 20), l.reflectivity = bits(32, 8), l.signal = bits(48, 16), l.near_ir = bits(64, 16);
      break;
    case P::RNG19_RFL8_SIG16_NIR16:
    case P::RNG19_RFL8_SIG16_NIR16_ZONE16:
      l = standard(12);
      l.range = bits(0, 19), l.reflectivity = bits(32, 8), l.signal = bits(48, 16), l.near_ir = bits(64, 16);
      break;
    case P::RNG19_RFL8_SIG16_NIR16_DUAL:
      l = standard(16);
      l.range = bits(0, 19), l.reflectivity = bits(24, 8), l.range2 = bits(32, 19);
      l.signal = bits(64, 16), l.near_ir = bits(96, 16);
      break;
    case P::RNG15_RFL8_NIR8:
      l = standard(4);
      l.range = bits(0, 15, 3), l.reflectivity = bits(16, 8), l.near_ir = bits(24, 8, 4);
      break;
    case P::FUSA_RNG15_RFL8_NIR8_DUAL:
    case P::RNG15_RFL8_NIR8_DUAL:
      l = standard(8);
      l.range = bits(0, 15, 3), l.reflectivity = bits(16, 8), l.near_ir = bits(24, 8, 4);
      l.range2 = bits(32, 15, 3);
      break;
    case P::RNG15_RFL8_NIR8_ZONE16:
      l = standard(8);
      l.range = bits(0, 15, 3), l.reflectivity = bits(16, 8), l.near_ir = bits(24, 8, 4);
      break;
    case P::OFF:
      l = standard(0);
      break;
  }
  return l;
}

uint64_t read_bytes(const uint8_t* p, int n) {
  uint64_t v = 0;
  std::memcpy(&v, p, size_t(n));  // little-endian host, as the sensor
  return v;
}

}  // namespace

const ProfileLayout& profile_layout(LidarProfile profile) {
  static const ProfileLayout layouts[] = {
      make_layout(LidarProfile::LEGACY),
      make_layout(LidarProfile::RNG19_RFL8_SIG16_NIR16),
      make_layout(LidarProfile::RNG19_RFL8_SIG16_NIR16_DUAL),
      make_layout(LidarProfile::RNG15_RFL8_NIR8),
      make_layout(LidarProfile::FUSA_RNG15_RFL8_NIR8_DUAL),
      make_layout(LidarProfile::RNG15_RFL8_NIR8_DUAL),
      make_layout(LidarProfile::RNG19_RFL8_SIG16_NIR16_ZONE16),
      make_layout(LidarProfile::RNG15_RFL8_NIR8_ZONE16),
      make_layout(LidarProfile::OFF),
  };
  return layouts[int(profile)];
}

size_t lidar_packet_size(const DataFormat& f) {
  if (f.lidar_profile == LidarProfile::OFF) return 0;
  const ProfileLayout& l = profile_layout(f.lidar_profile);
  const size_t column = size_t(l.column_header + f.pixels_per_column * l.pixel_size + l.column_footer);
  return size_t(l.packet_header) + size_t(f.columns_per_packet) * column + size_t(l.packet_footer);
}

size_t imu_packet_size(const DataFormat& f) {
  switch (f.imu_profile) {
    case ImuProfile::LEGACY:
      return kLegacyImuPacketSize;
    case ImuProfile::ACCEL32_GYRO32_NMEA:
      return size_t(kHeaderSize + kImuNmeaBlock + f.imu_measurements_per_packet * kImuRecordSize + kFooterSize);
    case ImuProfile::OFF:
      break;
  }
  return 0;
}

PacketFormat make_packet_format(const SensorInfo& info) {
  const DataFormat& f = info.format;
  PacketFormat p;
  p.lidar_profile = f.lidar_profile;
  p.imu_profile = f.imu_profile;
  p.header = f.header_type == HeaderType::FUSA && p.lidar_has_header() ? HeaderType::FUSA : HeaderType::STANDARD;
  p.layout = profile_layout(f.lidar_profile);
  p.columns_per_frame = f.columns_per_frame;
  p.pixels_per_column = f.pixels_per_column;
  p.columns_per_packet = f.columns_per_packet;
  p.column_window = f.column_window;
  p.column_size = size_t(p.layout.column_header + f.pixels_per_column * p.layout.pixel_size + p.layout.column_footer);
  p.lidar_packet_size = lidar_packet_size(f);
  p.imu_packet_size = imu_packet_size(f);
  p.imu_measurements_per_packet = f.imu_measurements_per_packet;
  p.max_frame_id = p.header == HeaderType::FUSA ? 0xFFFFFFFFu : 0xFFFFu;
  p.lidar_crc = stream_carries_crc(info.firmware.major, p.header, !p.lidar_has_header());
  p.imu_crc = stream_carries_crc(info.firmware.major, p.header, !p.imu_has_header());
  return p;
}

// Packet header, STANDARD: u16 packet_type @0, u16 frame_id @2, 24-bit init_id @4, 40-bit serial @7.
// FUSA: u8 packet_type @0, 24-bit init_id @1, u32 frame_id @4, 40-bit serial @11.
uint16_t header_packet_type(HeaderType h, const uint8_t* p) {
  return h == HeaderType::FUSA ? p[0] : read_le<uint16_t>(p);
}

uint32_t header_frame_id(HeaderType h, const uint8_t* p) {
  return h == HeaderType::FUSA ? read_le<uint32_t>(p + 4) : read_le<uint16_t>(p + 2);
}

uint32_t header_init_id(HeaderType h, const uint8_t* p) {
  return uint32_t(read_bytes(p + (h == HeaderType::FUSA ? 1 : 4), 3));
}

uint64_t header_serial(HeaderType h, const uint8_t* p) { return read_bytes(p + (h == HeaderType::FUSA ? 11 : 7), 5); }

uint32_t lidar_frame_id(const PacketFormat& f, const uint8_t* p) {
  return f.lidar_has_header() ? header_frame_id(f.header, p) : read_le<uint16_t>(p + kLegacyColumnFrameId);
}

int64_t frame_id_diff(const PacketFormat& f, uint32_t current, uint32_t other) {
  const int64_t span = int64_t(f.max_frame_id) + 1, half = int64_t(f.max_frame_id >> 1);
  int64_t d = int64_t(other) - int64_t(current);
  if (d < -half) d += span;
  else if (d > half) d -= span;
  return d;
}

uint64_t read_field(const FieldSpec& field, const uint8_t* pixel) {
  const uint64_t v = read_bytes(pixel + field.offset, field.bytes) & field.mask;
  return field.shift >= 0 ? v >> field.shift : v << -field.shift;
}

}  // namespace hisc::ouster
