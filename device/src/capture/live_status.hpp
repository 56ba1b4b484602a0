#pragma once
// What the status reports of the odometry and the sync jumps, read back from the ODOMETRY and SYNC messages that
// go through the daemon's MessageSink (so the status shows exactly what was published and logged).
#include <cstdint>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "capture/messages.hpp"

namespace hisc::capture {

class LiveStatus {
 public:
  // Any message; only ODOMETRY and SYNC are read. `mono_ns`: now.
  void on_message(const std::string& channel, const Bytes& encoded, int64_t mono_ns);
  // {"state", "processing_ms", "skipped_scans", "rate_hz"}, null before the first pose.
  nlohmann::json odometry(int64_t mono_ns) const;
  // [{"stream", "kind": "start"|"end", "peak_time_ns", "peak_height"}], the latest of each stream and kind.
  nlohmann::json sync_events() const;

 private:
  mutable std::mutex mutex_;
  bool has_pose_ = false;
  std::string state_;
  double processing_ms_ = 0;
  int64_t skipped_ = 0;
  mutable std::deque<int64_t> pose_times_;  // the last second's poses
  std::vector<nlohmann::json> events_;
};

const char* odometry_state_name(int8_t state);

}  // namespace hisc::capture
