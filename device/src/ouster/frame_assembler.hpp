#pragma once
// Lidar packets into frames (docs/ouster.md "Frames"): complete by the column window's packet slots,
// one newer frame filled while the current one waits, a reorder window of 4 packets.
#include <cstdint>
#include <optional>
#include <vector>

#include "ouster/packet_format.hpp"

namespace hisc::ouster {

struct LidarFrame {
  uint32_t frame_id = 0;
  int width = 0, height = 0;
  std::vector<uint32_t> range;   // H*W row-major, mm, first return
  std::vector<uint32_t> range2;  // H*W second return; empty unless the profile is dual
  std::vector<uint64_t> timestamp;        // W, ns; 0 where the column is missing or invalid
  std::vector<uint16_t> measurement_id;   // W
  std::vector<uint32_t> status;           // W, raw
  int packets = 0;  // packets received, repeats included
  bool complete = false;
};

struct AssemblyStats {
  uint64_t late = 0;       // packets of a frame already emitted (or older than the one being filled)
  uint64_t duplicate = 0;  // a slot that arrived again: it overwrites
  uint64_t complete = 0, partial = 0;
};

constexpr int kReorderWindow = 4;

class FrameAssembler {
 public:
  explicit FrameAssembler(const PacketFormat& format);

  // Adds one validated lidar packet; appends the frames it finishes to `out`, oldest first.
  void add(const uint8_t* packet, std::vector<LidarFrame>& out);
  // End of input: every open frame is emitted as partial.
  void finish(std::vector<LidarFrame>& out);
  // Hands a consumed frame back so that its buffers are reused (a long capture then allocates nothing).
  void recycle(LidarFrame&& frame);
  const AssemblyStats& stats() const { return stats_; }

 private:
  struct Open {
    LidarFrame frame;
    std::vector<bool> held;  // per packet slot
    int missing = 0;         // window slots not yet held
  };
  Open open_frame(uint32_t frame_id);
  Open* frame_for(uint32_t frame_id, std::vector<LidarFrame>& out);
  void fill(Open& open, const uint8_t* packet);
  void emit_current(std::vector<LidarFrame>& out);
  void settle(std::vector<LidarFrame>& out);

  PacketFormat format_;
  std::vector<bool> in_window_;  // per packet slot: the column window covers it
  std::optional<Open> current_;  // the oldest open frame
  std::optional<Open> pending_;  // the one newer frame filled while current_ waits
  std::optional<uint32_t> last_emitted_;
  std::vector<LidarFrame> spare_;  // recycled frames, at most two
  std::vector<uint32_t> tile_, tile2_;  // one packet's ranges, column-major
  std::vector<int> columns_;            // their measurement ids
  AssemblyStats stats_;
};

}  // namespace hisc::ouster
