#pragma once
// The lidar data format of a metadata file: from `lidar_data_format`, or from lidar_mode and the product line.
#include <optional>
#include <string>

#include "ouster/json_fields.hpp"
#include "ouster/metadata.hpp"

namespace hisc::ouster {

struct LidarMode {
  int columns = 0;
  int fps = 0;
};

// "1024x10" -> {1024, 10}; nullopt for text that is not one of the sensor's modes.
std::optional<LidarMode> parse_lidar_mode(const std::string& text);

// The beam count of a product line: "OS-1-128" -> 128, "OS-0-32-U1" -> 32.
std::optional<int> beams_of_product_line(const std::string& prod_line);

struct FormatSources {
  const Fields& format;   // lidar_data_format (nested) or data_format (flat)
  bool format_is_object;  // firmware 1.x answered a string instead
  const Fields& imu_format;
  const Fields& config;   // where lidar_mode sits
  const Fields& sensor;   // where prod_line sits
};

DataFormat parse_data_format(const FormatSources& in);

}  // namespace hisc::ouster
