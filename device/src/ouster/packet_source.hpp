#pragma once
// A pcap/pcapng file or an LCM log of one Ouster sensor, with its metadata, decoded step by step; or several
// in recording order (the device's rotated capture-NNNN.lcm files) as one stream.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "io/error.hpp"
#include "ouster/decoder.hpp"

namespace hisc::ouster {

// LCM log channels of the capture daemon (common/README.md).
inline constexpr const char* kLidarChannel = "OUSTER_LIDAR";
inline constexpr const char* kImuChannel = "OUSTER_IMU";
inline constexpr const char* kMetadataChannel = "OUSTER_METADATA";

// Datagrams with the stream their log names, if it names one.
class DatagramInput {
 public:
  virtual ~DatagramInput() = default;
  virtual bool next(io::Datagram& out, std::optional<Stream>& stream) = 0;
};

// Pcap or LCM log, told apart by the LCM sync word at byte 0.
std::unique_ptr<DatagramInput> open_datagrams(const std::string& path);

// The datagrams of every file in turn, each opened when the one before it ends (all must exist now).
std::unique_ptr<DatagramInput> open_datagrams(const std::vector<std::string>& paths);

// The metadata of an input: `metadata_path` if given; else the log's first OUSTER_METADATA message,
// or for a pcap the .json of the same name beside it.
SensorInfo input_metadata(const std::string& input, const std::string& metadata_path);

class PacketSource {
 public:
  PacketSource(const std::string& input, const std::string& metadata_path = "");
  // Files in recording order, one stream: a frame whose packets straddle two files assembles whole. The
  // metadata is `metadata_path`, else the first file's.
  PacketSource(const std::vector<std::string>& inputs, const std::string& metadata_path = "");

  // Appends what the next datagrams give; false once everything was delivered. A damaged input throws
  // hisc::Error naming the file, on the call after everything before the damage (open frames too); the files
  // after a damaged one are not read.
  bool next(Decoded& out);

  const SensorInfo& info() const { return decoder_.info(); }
  const PacketFormat& format() const { return decoder_.format(); }
  DecodeStats stats() const { return decoder_.stats(); }

 private:
  std::unique_ptr<DatagramInput> datagrams_;
  Decoder decoder_;
  bool done_ = false;
  std::optional<Error> damage_;
};

}  // namespace hisc::ouster
