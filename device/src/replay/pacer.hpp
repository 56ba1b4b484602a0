#pragma once
// Sends a timeline with its recorded timing, X times faster: sleeps until the next datagram is due, then sends
// every datagram that is due in one batch, so that falling behind for a moment is caught up at once.
#include <atomic>
#include <array>
#include <cstdint>
#include <functional>

#include "replay/timeline.hpp"
#include "replay/udp_sender.hpp"

namespace hisc::replay {

struct PaceOptions {
  double speed = 1.0;            // 0: as fast as possible
  double duration_s = 0.0;       // stop after this much wall time; 0: at the end of the timeline
  size_t max_batch = 64;
  double progress_every_s = 1.0;
};

struct PaceStats {
  std::array<uint64_t, kStreams> sent{};  // by Stream
  uint64_t batches = 0;
  double wall_s = 0.0;
  double recording_s = 0.0;      // recording time of the last datagram sent
  double max_late_ms = 0.0;      // worst lateness of a datagram against its deadline
  uint64_t late_over_1ms = 0;    // datagrams sent more than 1 ms after their deadline
  int loops = 0;
  uint64_t total() const { return sent[0] + sent[1] + sent[2]; }
};

// Runs until the timeline ends, the duration is over or `stop` is set; `progress` is called about once a
// progress_every_s of wall time and at the end.
PaceStats pace(Timeline& timeline, UdpSender& sender, const PaceOptions& options, const std::atomic<bool>& stop,
               const std::function<void(const PaceStats&)>& progress = {});

}  // namespace hisc::replay
