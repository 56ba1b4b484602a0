#pragma once
// The Ouster metadata as the daemon holds it: the text byte for byte, and what the decoders read from it.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "ouster/metadata.hpp"
#include "ouster/packet_format.hpp"

namespace hisc::capture {

struct SensorMetadata {
  std::string json_text;
  std::string source;  // file or URL it came from
  std::string serial;  // "" when unknown
  int64_t init_id = -1;
  std::optional<ouster::SensorInfo> info;  // absent when the text does not parse; then `problem` says why
  std::optional<ouster::PacketFormat> format;
  std::string problem;
};

using MetadataPtr = std::shared_ptr<const SensorMetadata>;

// Never throws: metadata that does not parse is still logged, with the reason kept.
MetadataPtr make_sensor_metadata(const std::string& json_text, const std::string& source);
// Throws hisc::Error when the file cannot be read or does not parse (a file the user named must be right).
MetadataPtr read_metadata_file(const std::string& path);

}  // namespace hisc::capture
