#pragma once
// IMU packets: validation and the samples they carry, in m/s^2 and rad/s.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ouster/packet_check.hpp"
#include "ouster/packet_format.hpp"

namespace hisc::ouster {

struct ImuSample {
  uint64_t timestamp = 0;  // ns, sensor clock (gyro_ts for LEGACY packets)
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();
};

Reject validate_imu_packet(const PacketFormat& format, const SensorInfo& info, const uint8_t* data, size_t size);

// Appends the samples of a validated packet: one for LEGACY, the valid records for ACCEL32_GYRO32_NMEA.
void parse_imu_samples(const PacketFormat& format, const uint8_t* packet, std::vector<ImuSample>& out);

}  // namespace hisc::ouster
