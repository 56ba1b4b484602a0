#include "ouster/imu_packet.hpp"

#include <cmath>

#include "io/bytes.hpp"

namespace hisc::ouster {

namespace {

using io::read_le;

// ouster-sdk converts LEGACY samples in float32; doing it in double would differ by up to 5e-7.
constexpr float kGravity = 9.80665f;
constexpr float kDegToRad = float(M_PI / 180.0);

Eigen::Vector3d floats(const uint8_t* p, float scale) {
  return {double(read_le<float>(p) * scale), double(read_le<float>(p + 4) * scale),
          double(read_le<float>(p + 8) * scale)};
}

}  // namespace

Reject validate_imu_packet(const PacketFormat& f, const SensorInfo& info, const uint8_t* data, size_t size) {
  PacketExpectation e;
  e.size = f.imu_packet_size;
  e.has_header = f.imu_has_header();  // LEGACY IMU packets carry no ids to check
  e.header = f.header;
  e.packet_type = kPacketTypeImu;
  e.crc = f.imu_crc;
  return check_packet(e, info, data, size);
}

void parse_imu_samples(const PacketFormat& f, const uint8_t* p, std::vector<ImuSample>& out) {
  if (f.imu_profile == ImuProfile::LEGACY) {
    ImuSample s;
    s.timestamp = read_le<uint64_t>(p + kLegacyImuGyroTs);
    s.accel = floats(p + kLegacyImuAccel, kGravity);
    s.gyro = floats(p + kLegacyImuGyro, kDegToRad);
    out.push_back(s);
    return;
  }
  for (int i = 0; i < f.imu_measurements_per_packet; ++i) {
    const uint8_t* r = p + kHeaderSize + kImuNmeaBlock + i * kImuRecordSize;
    if (!(read_le<uint16_t>(r + kImuRecordStatus) & 1)) continue;
    ImuSample s;
    s.timestamp = read_le<uint64_t>(r + kImuRecordTs);
    s.accel = floats(r + kImuRecordAccel, 1.0f);
    s.gyro = floats(r + kImuRecordGyro, 1.0f);
    out.push_back(s);
  }
}

}  // namespace hisc::ouster
