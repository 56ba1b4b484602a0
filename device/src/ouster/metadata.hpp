#pragma once
// Sensor metadata (the sensor's JSON, nested or legacy flat), checked by the rules of docs/ouster.md.
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ouster/profile.hpp"

namespace hisc::ouster {

using Mat4 = Eigen::Matrix4d;

struct ColumnWindow {
  int first = 0;
  int last = 0;  // inclusive; smaller than first when the window wraps past column 0
};

struct DataFormat {
  int columns_per_frame = 0;  // W
  int pixels_per_column = 0;  // H
  int columns_per_packet = 16;
  std::vector<int> pixel_shift_by_row;  // H entries
  ColumnWindow column_window;
  LidarProfile lidar_profile = LidarProfile::LEGACY;
  ImuProfile imu_profile = ImuProfile::LEGACY;
  HeaderType header_type = HeaderType::STANDARD;
  int imu_measurements_per_packet = 0;
  int imu_packets_per_frame = 0;
};

struct FirmwareVersion {
  int major = 0;  // 0 when neither image_rev nor build_rev names a version
  int minor = 0;
};

struct SensorInfo {
  std::string source;  // file name (or log channel) that errors name
  uint64_t serial = 0;   // prod_sn; 0 turns the packet check off
  uint32_t init_id = 0;  // initialization_id; 0 turns the packet check off
  std::string prod_line;
  std::string image_rev, build_rev;
  FirmwareVersion firmware;
  std::string lidar_mode;  // e.g. "1024x10", "" when absent
  int fps = 0;
  std::optional<int> udp_port_lidar, udp_port_imu;  // absent: classify datagrams by size
  std::vector<double> beam_altitude_angles, beam_azimuth_angles;  // degrees, H each
  double lidar_origin_to_beam_origin_mm = 0;
  Mat4 beam_to_lidar_transform = Mat4::Identity();
  Mat4 lidar_to_sensor_transform = Mat4::Identity();
  Mat4 imu_to_sensor_transform = Mat4::Identity();
  DataFormat format;
  std::string json_text;
};

// Throws hisc::Error with one line `SOURCE: FIELD: what is wrong`.
SensorInfo parse_metadata(const std::string& json_text, const std::string& source);
SensorInfo load_metadata(const std::string& path);

}  // namespace hisc::ouster
