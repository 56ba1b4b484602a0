#pragma once
// Several sources merged into one time order, from time 0; with looping, every source starts again together
// once all have ended, one loop later on the clock.
#include <array>
#include <memory>
#include <vector>

#include "replay/outgoing.hpp"

namespace hisc::replay {

class Timeline {
 public:
  // Only the streams in `wanted` (indexed by Stream) are given out.
  Timeline(std::vector<std::unique_ptr<Source>> sources, bool loop,
           std::array<bool, kStreams> wanted = {true, true, true});
  // The next datagram of all sources; false when all ended (never with looping, unless all are empty).
  bool next(Outgoing& out);
  int loops_done() const { return loops_; }

 private:
  void refill(size_t i);
  bool next_any(Outgoing& out);

  std::vector<std::unique_ptr<Source>> sources_;
  std::vector<Outgoing> head_;   // each source's next datagram
  std::vector<bool> has_head_;
  bool loop_;
  std::array<bool, kStreams> wanted_;
  int loops_ = 0;
  int64_t loop_offset_ns_ = 0;
  int64_t last_ns_ = 0;          // latest recording time of this loop
  int64_t step_ns_ = 1000000;    // a loop starts this long after the last datagram of the previous one
};

}  // namespace hisc::replay
