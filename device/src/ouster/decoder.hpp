#pragma once
// One sensor's datagrams into frames and IMU samples: classify by port (or size), validate, assemble.
#include <cstdint>
#include <optional>
#include <vector>

#include "io/datagram.hpp"
#include "ouster/frame_assembler.hpp"
#include "ouster/imu_packet.hpp"
#include "ouster/metadata.hpp"
#include "ouster/packet_check.hpp"
#include "ouster/packet_format.hpp"

namespace hisc::ouster {

enum class Stream { lidar, imu };

struct DecodeStats {
  uint64_t lidar_packets = 0, imu_packets = 0;  // accepted
  uint64_t other_port = 0;                      // datagrams of neither stream
  RejectCounts lidar_rejects{}, imu_rejects{};  // indexed by Reject
  AssemblyStats frames;
};

struct Decoded {
  std::vector<LidarFrame> frames;
  std::vector<ImuSample> imu;
  bool empty() const { return frames.empty() && imu.empty(); }
};

class Decoder {
 public:
  explicit Decoder(SensorInfo info);

  // `stream`: the stream a log already named (its LCM channel); nullopt classifies by port or size.
  void add(const io::Datagram& datagram, std::optional<Stream> stream, Decoded& out);
  void finish(Decoded& out);
  // A consumed frame's buffers, for the next frames (see FrameAssembler::recycle).
  void recycle(LidarFrame&& frame) { assembler_.recycle(std::move(frame)); }

  const SensorInfo& info() const { return info_; }
  const PacketFormat& format() const { return format_; }
  DecodeStats stats() const;

 private:
  std::optional<Stream> classify(const io::Datagram& datagram) const;

  SensorInfo info_;
  PacketFormat format_;
  FrameAssembler assembler_;
  DecodeStats stats_;
};

}  // namespace hisc::ouster
