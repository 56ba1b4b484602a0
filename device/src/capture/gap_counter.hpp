#pragma once
// Missing sensor packets and frames, counted from the ids the sensors put in them: Ouster lidar packets by frame id
// and measurement id, Ouster IMU packets by their sensor timestamps, PN Studio frames by their frame index.
#include <cstdint>
#include <optional>

#include "ouster/packet_format.hpp"

namespace hisc::capture {

// Counts positions skipped in a sequence; a jump back or a jump of more than max_jump (a restarted sensor) starts
// counting afresh without adding a gap.
class SequenceGaps {
 public:
  explicit SequenceGaps(int64_t max_jump) : max_jump_(max_jump) {}
  // Returns the gaps this position reveals.
  int64_t add(int64_t position);
  int64_t gaps() const { return gaps_; }
  void reset() { last_.reset(); }

 private:
  int64_t max_jump_;
  std::optional<int64_t> last_;
  int64_t gaps_ = 0;
};

// Lidar packets: position = unwrapped frame id * packets per frame + packet slot.
class LidarGaps {
 public:
  explicit LidarGaps(const ouster::PacketFormat& format);
  int64_t add(const uint8_t* validated_packet);
  int64_t gaps() const { return seq_.gaps(); }

 private:
  ouster::PacketFormat format_;
  int packets_per_frame_;
  std::optional<uint32_t> last_frame_id_;
  int64_t frame_unwrapped_ = 0;
  SequenceGaps seq_;
};

// IMU packets: the sensor timestamp advances by one period per packet; a longer step is that many lost.
class TimestampGaps {
 public:
  explicit TimestampGaps(int64_t period_ns) : period_ns_(period_ns) {}
  int64_t add(uint64_t sensor_ns);
  int64_t gaps() const { return gaps_; }

 private:
  int64_t period_ns_;
  std::optional<uint64_t> last_;
  int64_t gaps_ = 0;
};

}  // namespace hisc::capture
