#include "ouster/metadata.hpp"

#include <cmath>

#include <array>
#include <cctype>
#include <fstream>
#include <iterator>

#include "io/error.hpp"
#include "ouster/data_format.hpp"
#include "ouster/json_fields.hpp"
#include "ouster/packet_format.hpp"

namespace hisc::ouster {

namespace {

// The sections of the nested form, in the order a missing one is reported.
constexpr std::array<const char*, 7> kSections{"sensor_info",      "beam_intrinsics", "imu_intrinsics",
                                               "lidar_intrinsics", "config_params",   "lidar_data_format",
                                               "calibration_status"};

const Json* member(const Json& object, const char* key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

// "ousteros-image-prod-aries-v2.3.0+2022..." or "v2.1.1": the first v<major>.<minor>.
std::optional<FirmwareVersion> find_version(const std::string& text) {
  for (size_t i = 0; i + 3 < text.size(); ++i) {
    if (text[i] != 'v' || !std::isdigit((unsigned char)text[i + 1])) continue;
    size_t j = i + 1;
    int major = 0, minor = 0;
    while (j < text.size() && std::isdigit((unsigned char)text[j])) major = major * 10 + (text[j++] - '0');
    if (j + 1 >= text.size() || text[j] != '.' || !std::isdigit((unsigned char)text[j + 1])) continue;
    for (++j; j < text.size() && std::isdigit((unsigned char)text[j]);) minor = minor * 10 + (text[j++] - '0');
    return FirmwareVersion{major, minor};
  }
  return std::nullopt;
}

double default_beam_origin_mm(const std::string& prod_line) {
  if (prod_line.rfind("OS-0-", 0) == 0) return 27.67;
  if (prod_line.rfind("OS-1-", 0) == 0) return 15.806;
  if (prod_line.rfind("OS-2-", 0) == 0) return 13.762;
  return 12.163;
}

Mat4 row_major(const std::array<double, 16>& v) {
  Mat4 m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = v[size_t(i)];
  return m;
}

Mat4 transform(const Fields& fields, const std::string& key, const Mat4& fallback) {
  const auto v = fields.numbers(key);
  if (!v) return fallback;
  if (v->size() != 16) fields.fail(key, "needs 16 numbers (4x4 row-major), has " + std::to_string(v->size()));
  std::array<double, 16> a{};
  std::copy(v->begin(), v->end(), a.begin());
  return row_major(a);
}

std::vector<double> beam_angles(const Fields& beam, const std::string& key, int beams) {
  const auto v = beam.numbers(key);
  if (!v) beam.fail(key, "missing");
  if (int(v->size()) != beams)
    beam.fail(key, "has " + std::to_string(v->size()) + " numbers, pixels_per_column needs " + std::to_string(beams));
  bool all_zero = true;
  for (double a : *v) all_zero = all_zero && a == 0.0;
  if (all_zero) beam.fail(key, "all zero (an uncalibrated sensor)");
  for (double a : *v)
    if (std::fabs(a) > 360.0) beam.fail(key, "holds " + std::to_string(a) + ", not an angle in degrees");
  return *v;
}

std::optional<int> port(const Fields& config, const std::string& key) {
  const auto v = config.integer(key);
  if (v && (*v < 0 || *v > 65535)) config.fail(key, "not a UDP port: " + std::to_string(*v));
  return v ? std::optional<int>(int(*v)) : std::nullopt;
}

Json parse_json(const std::string& text, const std::string& source) {
  try {
    Json root = Json::parse(text);
    if (!root.is_object()) throw Error(source + ": (document): not a JSON object");
    return root;
  } catch (const Json::parse_error& e) {
    throw Error(source + ": (document): not valid JSON (at byte " + std::to_string(e.byte) + ")");
  }
}

}  // namespace

SensorInfo parse_metadata(const std::string& json_text, const std::string& source) {
  const Json root = parse_json(json_text, source);
  int present = 0;
  for (const char* key : kSections) present += member(root, key) != nullptr;
  if (present > 0 && present < int(kSections.size()))
    for (const char* key : kSections)
      if (!member(root, key))
        throw Error(source + ": " + key + ": missing (the nested form needs all " + std::to_string(kSections.size()) +
                    " sections, this file has " + std::to_string(present) + ")");
  const bool nested = present > 0;
  // Legacy flat files keep every key at the top level and the data format under `data_format`.
  auto section = [&](const char* key) {
    return nested ? Fields(source, member(root, key), key) : Fields(source, &root, "");
  };
  const Fields sensor = section("sensor_info"), beam = section("beam_intrinsics"), config = section("config_params");
  const Fields lidar_intrinsics = section("lidar_intrinsics"), imu_intrinsics = section("imu_intrinsics");
  const char* format_key = nested ? "lidar_data_format" : "data_format";
  const Json* format_json = member(root, format_key);
  const Fields format(source, format_json, format_key);
  const Fields imu_format(source, member(root, "imu_data_format"), "imu_data_format");

  SensorInfo info;
  info.source = source;
  info.json_text = json_text;
  info.prod_line = sensor.text("prod_line").value_or("");
  info.serial = sensor.leading_digits("prod_sn").value_or(0);
  const long long init_id = sensor.integer("initialization_id").value_or(0);
  if (init_id < 0 || init_id > 0xFFFFFF)
    sensor.fail("initialization_id", "does not fit the 24 bits of a packet header");
  info.init_id = uint32_t(init_id);
  info.image_rev = sensor.text("image_rev").value_or("");
  info.build_rev = sensor.text("build_rev").value_or("");
  info.firmware = find_version(info.image_rev).value_or(find_version(info.build_rev).value_or(FirmwareVersion{}));
  info.lidar_mode = config.text("lidar_mode").value_or("");
  info.udp_port_lidar = port(config, "udp_port_lidar");
  info.udp_port_imu = port(config, "udp_port_imu");

  const bool format_is_object = format_json && format_json->is_object();
  info.format = parse_data_format({format, format_is_object, imu_format, config, sensor});
  const auto mode = parse_lidar_mode(info.lidar_mode);
  info.fps = int(format.integer("fps").value_or(mode ? mode->fps : 0));

  const int beams = info.format.pixels_per_column;
  info.beam_altitude_angles = beam_angles(beam, "beam_altitude_angles", beams);
  info.beam_azimuth_angles = beam_angles(beam, "beam_azimuth_angles", beams);
  info.lidar_origin_to_beam_origin_mm =
      beam.number("lidar_origin_to_beam_origin_mm").value_or(default_beam_origin_mm(info.prod_line));
  Mat4 beam_default = Mat4::Identity();
  beam_default(0, 3) = info.lidar_origin_to_beam_origin_mm;
  info.beam_to_lidar_transform = transform(beam, "beam_to_lidar_transform", beam_default);
  info.lidar_to_sensor_transform = transform(lidar_intrinsics, "lidar_to_sensor_transform",
                                             row_major({-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 36.18, 0, 0, 0, 1}));
  info.imu_to_sensor_transform = transform(imu_intrinsics, "imu_to_sensor_transform",
                                           row_major({1, 0, 0, 6.253, 0, 1, 0, -11.775, 0, 0, 1, 7.645, 0, 0, 0, 1}));

  // A sensor told to send no lidar data (port 0 or no destination) sends none, whatever the profile says.
  if (info.udp_port_lidar == 0 || config.text("udp_dest") == std::string())
    info.format.lidar_profile = LidarProfile::OFF;
  const size_t packet = lidar_packet_size(info.format);
  if (packet > 65535)
    throw Error(source + ": " + format_key + ": lidar packets of " + std::to_string(packet) +
                " bytes exceed the 65535 a UDP datagram holds");
  return info;
}

SensorInfo load_metadata(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw file_error(path, "cannot be read");
  const std::string text{std::istreambuf_iterator<char>(f), {}};
  return parse_metadata(text, path);
}

}  // namespace hisc::ouster
