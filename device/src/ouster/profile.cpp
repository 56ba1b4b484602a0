#include "ouster/profile.hpp"

#include <array>
#include <utility>

namespace hisc::ouster {

namespace {

using L = LidarProfile;
constexpr std::array<std::pair<L, const char*>, 9> kLidarNames{{
    {L::LEGACY, "LEGACY"},
    {L::RNG19_RFL8_SIG16_NIR16, "RNG19_RFL8_SIG16_NIR16"},
    {L::RNG19_RFL8_SIG16_NIR16_DUAL, "RNG19_RFL8_SIG16_NIR16_DUAL"},
    {L::RNG15_RFL8_NIR8, "RNG15_RFL8_NIR8"},
    {L::FUSA_RNG15_RFL8_NIR8_DUAL, "FUSA_RNG15_RFL8_NIR8_DUAL"},
    {L::RNG15_RFL8_NIR8_DUAL, "RNG15_RFL8_NIR8_DUAL"},
    {L::RNG19_RFL8_SIG16_NIR16_ZONE16, "RNG19_RFL8_SIG16_NIR16_ZONE16"},
    {L::RNG15_RFL8_NIR8_ZONE16, "RNG15_RFL8_NIR8_ZONE16"},
    {L::OFF, "OFF"},
}};

constexpr std::array<std::pair<ImuProfile, const char*>, 3> kImuNames{{
    {ImuProfile::LEGACY, "LEGACY"},
    {ImuProfile::ACCEL32_GYRO32_NMEA, "ACCEL32_GYRO32_NMEA"},
    {ImuProfile::OFF, "OFF"},
}};

constexpr std::array<std::pair<HeaderType, const char*>, 2> kHeaderNames{{
    {HeaderType::STANDARD, "STANDARD"},
    {HeaderType::FUSA, "FUSA"},
}};

template <typename Table, typename E>
const char* lookup_name(const Table& table, E value) {
  for (const auto& [v, text] : table)
    if (v == value) return text;
  return "?";
}

template <typename E, typename Table>
std::optional<E> lookup_value(const Table& table, const std::string& text) {
  for (const auto& [v, name] : table)
    if (text == name) return v;
  return std::nullopt;
}

}  // namespace

const char* name(LidarProfile profile) { return lookup_name(kLidarNames, profile); }
const char* name(ImuProfile profile) { return lookup_name(kImuNames, profile); }
const char* name(HeaderType header) { return lookup_name(kHeaderNames, header); }

std::optional<LidarProfile> lidar_profile_from_name(const std::string& text) {
  return lookup_value<LidarProfile>(kLidarNames, text);
}
std::optional<ImuProfile> imu_profile_from_name(const std::string& text) {
  return lookup_value<ImuProfile>(kImuNames, text);
}
std::optional<HeaderType> header_type_from_name(const std::string& text) {
  return lookup_value<HeaderType>(kHeaderNames, text);
}

}  // namespace hisc::ouster
