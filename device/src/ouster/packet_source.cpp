#include "ouster/packet_source.hpp"

#include <cstdlib>
#include <filesystem>

#include "hiscmsg/raw_packet_t.hpp"
#include "hiscmsg/sensor_metadata_t.hpp"
#include "io/lcm_log_reader.hpp"
#include "io/pcap_reader.hpp"

namespace hisc::ouster {

namespace {

class PcapInput : public DatagramInput {
 public:
  explicit PcapInput(const std::string& path) : reader_(path) {}
  bool next(io::Datagram& out, std::optional<Stream>& stream) override {
    stream.reset();
    return reader_.next(out);
  }

 private:
  io::PcapReader reader_;
};

uint16_t port_of(const std::string& address) {  // "10.5.5.87:7502"
  const size_t colon = address.rfind(':');
  return colon == std::string::npos ? 0 : uint16_t(std::strtoul(address.c_str() + colon + 1, nullptr, 10));
}

class LcmInput : public DatagramInput {
 public:
  explicit LcmInput(const std::string& path) : reader_(path) {}
  bool next(io::Datagram& out, std::optional<Stream>& stream) override {
    io::LcmEvent e;
    while (reader_.next(e)) {
      const bool lidar = e.channel == kLidarChannel;
      if (!lidar && e.channel != kImuChannel) continue;
      hiscmsg::raw_packet_t m;
      if (m.decode(e.data.data(), 0, int(e.data.size())) < 0)
        throw file_error(reader_.path(), "event " + std::to_string(reader_.events_read()) + " on " + e.channel +
                                             " is not a raw_packet_t");
      out.time_ns = m.host_real_ns;
      out.src_port = port_of(m.source);
      out.dst_port = uint16_t(m.port);
      out.payload = std::move(m.data);
      stream = lidar ? Stream::lidar : Stream::imu;
      return true;
    }
    return false;
  }

 private:
  io::LcmLogReader reader_;
};

class ChainedInput : public DatagramInput {
 public:
  explicit ChainedInput(std::vector<std::string> paths) : paths_(std::move(paths)) {
    for (const auto& p : paths_)
      if (!std::filesystem::is_regular_file(p)) throw file_error(p, "no such file");
  }
  bool next(io::Datagram& out, std::optional<Stream>& stream) override {
    for (;;) {
      if (!current_) {
        if (next_path_ == paths_.size()) return false;
        current_ = open_datagrams(paths_[next_path_++]);
      }
      if (current_->next(out, stream)) return true;
      current_.reset();
    }
  }

 private:
  std::vector<std::string> paths_;
  size_t next_path_ = 0;
  std::unique_ptr<DatagramInput> current_;
};

SensorInfo log_metadata(const std::string& path) {
  io::LcmLogReader reader(path);
  io::LcmEvent e;
  while (reader.next(e)) {
    if (e.channel != kMetadataChannel) continue;
    hiscmsg::sensor_metadata_t m;
    if (m.decode(e.data.data(), 0, int(e.data.size())) < 0)
      throw file_error(path, std::string("event ") + std::to_string(reader.events_read()) + " on " +
                                 kMetadataChannel + " is not a sensor_metadata_t");
    return parse_metadata(m.json, path + " (" + kMetadataChannel + ")");
  }
  throw file_error(path, std::string("no ") + kMetadataChannel + " message in the log: give the metadata file");
}

}  // namespace

std::unique_ptr<DatagramInput> open_datagrams(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw file_error(path, "no such file");
  if (io::is_lcm_log(path)) return std::make_unique<LcmInput>(path);
  return std::make_unique<PcapInput>(path);
}

std::unique_ptr<DatagramInput> open_datagrams(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("no input files");
  if (paths.size() == 1) return open_datagrams(paths.front());
  return std::make_unique<ChainedInput>(paths);
}

SensorInfo input_metadata(const std::string& input, const std::string& metadata_path) {
  if (!metadata_path.empty()) return load_metadata(metadata_path);
  if (io::is_lcm_log(input)) return log_metadata(input);
  const std::string beside = std::filesystem::path(input).replace_extension(".json").string();
  if (!std::filesystem::is_regular_file(beside))
    throw file_error(input, "no metadata: give the metadata file (" + beside + " does not exist)");
  return load_metadata(beside);
}

PacketSource::PacketSource(const std::string& input, const std::string& metadata_path)
    : datagrams_(open_datagrams(input)), decoder_(input_metadata(input, metadata_path)) {}

PacketSource::PacketSource(const std::vector<std::string>& inputs, const std::string& metadata_path)
    : datagrams_(open_datagrams(inputs)),
      decoder_(input_metadata(inputs.front(), metadata_path)) {}

bool PacketSource::next(Decoded& out) {
  if (damage_) {
    const Error e = *damage_;
    damage_.reset();
    throw e;
  }
  if (done_) return false;
  const size_t frames = out.frames.size(), imu = out.imu.size();
  auto grew = [&] { return out.frames.size() > frames || out.imu.size() > imu; };
  io::Datagram d;
  std::optional<Stream> stream;
  try {
    while (!grew()) {
      if (!datagrams_->next(d, stream)) break;
      decoder_.add(d, stream, out);
    }
    if (grew()) return true;
  } catch (const Error& e) {
    damage_ = e;  // deliver the frames still open first, then report the damage
  }
  decoder_.finish(out);
  done_ = true;
  if (grew()) return true;
  return next(out);
}

}  // namespace hisc::ouster
