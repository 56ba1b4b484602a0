#include "ouster/data_format.hpp"

#include <array>
#include <cstdlib>

namespace hisc::ouster {

namespace {

constexpr std::array<const char*, 6> kModes{"512x10", "512x20", "1024x10", "1024x20", "2048x10", "4096x5"};

// ouster-sdk's default shifts: 4 beams staggered by 3 W/512 columns, repeated over 64 beams, then 0.
std::vector<int> default_pixel_shift(int columns, int beams) {
  std::vector<int> shift(size_t(beams), 0);
  for (int r = 0; r < beams && r < 64; ++r) shift[size_t(r)] = 3 * (3 - r % 4) * columns / 512;
  return shift;
}

DataFormat format_from_mode(const FormatSources& in) {
  const auto mode_text = in.config.text("lidar_mode");
  if (!mode_text) in.config.fail("lidar_mode", "missing (needed because the data format is not given)");
  const auto mode = parse_lidar_mode(*mode_text);
  if (!mode) in.config.fail("lidar_mode", "unknown mode '" + *mode_text + "'");
  const std::string prod_line = in.sensor.text("prod_line").value_or("");
  const auto beams = beams_of_product_line(prod_line);
  if (!beams)
    in.sensor.fail("prod_line", "no beam count in '" + prod_line + "' (needed because the data format is not given)");
  DataFormat f;
  f.columns_per_frame = mode->columns;
  f.pixels_per_column = *beams;
  f.columns_per_packet = 16;
  f.pixel_shift_by_row = default_pixel_shift(f.columns_per_frame, f.pixels_per_column);
  f.column_window = {0, f.columns_per_frame - 1};
  return f;
}

std::vector<int> pixel_shift(const Fields& format, int beams) {
  const Json* v = format.find("pixel_shift_by_row");
  if (!v) format.fail("pixel_shift_by_row", "missing");
  if (!v->is_array()) format.fail("pixel_shift_by_row", "not a list of integers");
  std::vector<int> shift;
  for (const auto& x : *v) {
    if (!x.is_number_integer()) format.fail("pixel_shift_by_row", "not a list of integers");
    shift.push_back(x.get<int>());
  }
  shift.resize(size_t(beams), 0);  // as ouster-sdk: padded with 0 or cut to the beam count
  return shift;
}

ColumnWindow column_window(const Fields& format, int columns) {
  const auto v = format.numbers("column_window");
  if (!v) return {0, columns - 1};
  if (v->size() != 2) format.fail("column_window", "needs 2 column indices, has " + std::to_string(v->size()));
  for (double c : *v)
    if (c < 0 || c >= columns || c != int(c))
      format.fail("column_window", "column " + std::to_string(c) + " outside 0.." + std::to_string(columns - 1));
  return {int((*v)[0]), int((*v)[1])};
}

// The sizes every Ouster sensor stays within: beyond them the file is damaged, not a bigger sensor.
constexpr long long kMaxColumns = 4096, kMaxBeams = 256;

long long bounded(const Fields& format, const std::string& key, long long max) {
  const long long v = format.positive_integer(key);
  if (v > max) format.fail(key, std::to_string(v) + " is more than any sensor has (" + std::to_string(max) + ")");
  return v;
}

DataFormat format_from_object(const Fields& format) {
  DataFormat f;
  f.columns_per_frame = int(bounded(format, "columns_per_frame", kMaxColumns));
  f.pixels_per_column = int(bounded(format, "pixels_per_column", kMaxBeams));
  f.columns_per_packet = int(bounded(format, "columns_per_packet", f.columns_per_frame));
  f.pixel_shift_by_row = pixel_shift(format, f.pixels_per_column);
  f.column_window = column_window(format, f.columns_per_frame);
  if (const auto p = format.text("udp_profile_lidar")) {
    const auto profile = lidar_profile_from_name(*p);
    if (!profile) format.fail("udp_profile_lidar", "unknown profile '" + *p + "'");
    f.lidar_profile = *profile;
  }
  if (const auto p = format.text("udp_profile_imu")) {
    const auto profile = imu_profile_from_name(*p);
    if (!profile) format.fail("udp_profile_imu", "unknown profile '" + *p + "'");
    f.imu_profile = *profile;
  }
  f.header_type = f.lidar_profile == LidarProfile::FUSA_RNG15_RFL8_NIR8_DUAL ? HeaderType::FUSA : HeaderType::STANDARD;
  if (const auto h = format.text("header_type")) {
    const auto header = header_type_from_name(*h);
    if (!header) format.fail("header_type", "unknown header type '" + *h + "'");
    f.header_type = *header;
  }
  return f;
}

int non_negative(const Fields& fields, const std::string& key) {
  const long long v = fields.integer(key).value_or(0);
  if (v < 0) fields.fail(key, "must not be negative, is " + std::to_string(v));
  return int(v);
}

}  // namespace

std::optional<LidarMode> parse_lidar_mode(const std::string& text) {
  for (const char* mode : kModes) {
    if (text != mode) continue;
    char* end = nullptr;
    const long columns = std::strtol(mode, &end, 10);
    return LidarMode{int(columns), int(std::strtol(end + 1, nullptr, 10))};
  }
  return std::nullopt;
}

std::optional<int> beams_of_product_line(const std::string& prod_line) {
  // The third dash-separated part: OS-1-128, OS-0-32-U1, OS-1-64-AH.
  const size_t a = prod_line.find('-');
  const size_t b = a == std::string::npos ? a : prod_line.find('-', a + 1);
  if (b == std::string::npos) return std::nullopt;
  char* end = nullptr;
  const long beams = std::strtol(prod_line.c_str() + b + 1, &end, 10);
  if (end == prod_line.c_str() + b + 1 || (*end != '\0' && *end != '-') || beams <= 0) return std::nullopt;
  return int(beams);
}

DataFormat parse_data_format(const FormatSources& in) {
  DataFormat f = in.format_is_object ? format_from_object(in.format) : format_from_mode(in);
  f.imu_measurements_per_packet = non_negative(in.imu_format, "imu_measurements_per_packet");
  f.imu_packets_per_frame = non_negative(in.imu_format, "imu_packets_per_frame");
  return f;
}

}  // namespace hisc::ouster
