#include "replay/timeline.hpp"

#include <algorithm>
#include <utility>

namespace hisc::replay {

Timeline::Timeline(std::vector<std::unique_ptr<Source>> sources, bool loop, std::array<bool, kStreams> wanted)
    : sources_(std::move(sources)),
      head_(sources_.size()),
      has_head_(sources_.size(), false),
      loop_(loop),
      wanted_(wanted) {
  for (size_t i = 0; i < sources_.size(); ++i) refill(i);
}

void Timeline::refill(size_t i) { has_head_[i] = sources_[i]->next(head_[i]); }

bool Timeline::next(Outgoing& out) {
  while (next_any(out))
    if (wanted_[size_t(out.stream)]) return true;
  return false;
}

bool Timeline::next_any(Outgoing& out) {
  if (std::none_of(has_head_.begin(), has_head_.end(), [](bool b) { return b; })) {
    if (!loop_) return false;
    bool any = false;
    for (size_t i = 0; i < sources_.size(); ++i) {
      sources_[i]->rewind();
      refill(i);
      any = any || has_head_[i];
    }
    if (!any) return false;
    loop_offset_ns_ += last_ns_ + step_ns_;
    last_ns_ = 0;
    ++loops_;
  }
  size_t best = sources_.size();
  for (size_t i = 0; i < sources_.size(); ++i)
    if (has_head_[i] && (best == sources_.size() || head_[i].time_ns < head_[best].time_ns)) best = i;
  std::swap(out, head_[best]);
  last_ns_ = std::max(last_ns_, out.time_ns);
  out.time_ns += loop_offset_ns_;
  refill(best);
  return true;
}

}  // namespace hisc::replay
