#include "capture/live_status.hpp"

#include <hiscmsg/odometry_pose_t.hpp>
#include <hiscmsg/sync_event_t.hpp>

namespace hisc::capture {

namespace {
constexpr int64_t kRateWindowNs = 1000000000;
}

const char* odometry_state_name(int8_t state) {
  switch (state) {
    case hiscmsg::odometry_pose_t::STATE_INITIALIZING: return "initializing";
    case hiscmsg::odometry_pose_t::STATE_TRACKING: return "tracking";
    case hiscmsg::odometry_pose_t::STATE_DEGRADED: return "degraded";
    case hiscmsg::odometry_pose_t::STATE_LOST: return "lost";
  }
  return "unknown";
}

void LiveStatus::on_message(const std::string& channel, const Bytes& encoded, int64_t mono_ns) {
  if (channel == kChannelOdometry) {
    hiscmsg::odometry_pose_t pose;
    if (pose.decode(encoded.data(), 0, int(encoded.size())) <= 0) return;
    std::lock_guard<std::mutex> lock(mutex_);
    has_pose_ = true;
    state_ = odometry_state_name(pose.state);
    processing_ms_ = pose.processing_ms;
    skipped_ += pose.skipped_scans;
    pose_times_.push_back(mono_ns);
  } else if (channel == kChannelSync) {
    hiscmsg::sync_event_t e;
    if (e.decode(encoded.data(), 0, int(encoded.size())) <= 0) return;
    const std::string kind = e.kind == hiscmsg::sync_event_t::KIND_END ? "end" : "start";
    nlohmann::json entry = {{"stream", e.stream}, {"kind", kind}, {"peak_time_ns", e.peak_time_ns},
                            {"peak_height", e.peak_height}};
    std::lock_guard<std::mutex> lock(mutex_);
    // The detector reports a higher hop of the same jump, or a later end jump, again: it replaces the earlier.
    for (auto& old : events_)
      if (old["stream"] == e.stream && old["kind"] == kind) {
        old = std::move(entry);
        return;
      }
    events_.push_back(std::move(entry));
  }
}

nlohmann::json LiveStatus::odometry(int64_t mono_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!has_pose_) return nullptr;
  while (!pose_times_.empty() && pose_times_.front() <= mono_ns - kRateWindowNs) pose_times_.pop_front();
  return {{"state", state_}, {"processing_ms", processing_ms_}, {"skipped_scans", skipped_},
          {"rate_hz", double(pose_times_.size())}};
}

nlohmann::json LiveStatus::sync_events() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return nlohmann::json(events_);
}

}  // namespace hisc::capture
