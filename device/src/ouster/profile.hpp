#pragma once
// The packet profiles a sensor can be configured with, by the names its metadata uses.
#include <optional>
#include <string>

namespace hisc::ouster {

enum class LidarProfile {
  LEGACY,
  RNG19_RFL8_SIG16_NIR16,
  RNG19_RFL8_SIG16_NIR16_DUAL,
  RNG15_RFL8_NIR8,
  FUSA_RNG15_RFL8_NIR8_DUAL,
  RNG15_RFL8_NIR8_DUAL,
  RNG19_RFL8_SIG16_NIR16_ZONE16,
  RNG15_RFL8_NIR8_ZONE16,
  OFF,
};

enum class ImuProfile { LEGACY, ACCEL32_GYRO32_NMEA, OFF };

enum class HeaderType { STANDARD, FUSA };

const char* name(LidarProfile profile);
const char* name(ImuProfile profile);
const char* name(HeaderType header);

// Unknown names give nullopt: the caller reports them (ouster-sdk silently reads them as LEGACY).
std::optional<LidarProfile> lidar_profile_from_name(const std::string& text);
std::optional<ImuProfile> imu_profile_from_name(const std::string& text);
std::optional<HeaderType> header_type_from_name(const std::string& text);

}  // namespace hisc::ouster
