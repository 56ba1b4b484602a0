#pragma once
// The sync jumps as they happen, on one height signal (the odometry's LiDAR height, or a performer's hips height
// from PN Studio): a rise of more than `rise_m` above the standing level that lands again within
// `max_duration_s`, its apex time refined by a least-squares parabola over the flight samples (the top part of
// the jump, where the body is in free fall). The first jump is the start jump; a jump at least `end_after_s`
// after it is an end jump (every later one replaces the previous end), one sooner a repeated start jump.
#include <cstdint>
#include <deque>
#include <optional>
#include <string>

#include "hiscmsg/sync_event_t.hpp"

namespace hisc::sync {

struct JumpDetectorOptions {
  double rise_m = 0.10;             // above the standing level: a jump has begun
  double landed_m = 0.05;           // back within this of the standing level: it has landed
  double max_duration_s = 0.6;      // from crossing rise_m to landing
  double standing_window_s = 1.0;   // the standing level is the median height over this window ...
  double standing_lag_s = 0.4;      // ... ending this long before the sample (a jump's crouch stays out of it)
  double fit_fraction = 0.5;        // flight samples: higher than this fraction of the apex above standing
  double end_after_s = 10.0;        // a jump this long after the start jump is an end jump
  double group_gap_s = 1.0;         // a takeoff this soon after the last landing: the same sync jump (hops)
};

enum class JumpKind : int8_t { start = hiscmsg::sync_event_t::KIND_START, end = hiscmsg::sync_event_t::KIND_END };

struct JumpEvent {
  JumpKind kind = JumpKind::start;
  int64_t peak_time_ns = 0;    // on the signal's own clock
  double peak_height_m = 0.0;  // apex above the standing level
  double prominence_m = 0.0;   // apex above the lowest height between the standing window and the landing
  double highest_sample_m = 0.0;  // the highest sample of the jump (on the signal's own scale)
  double fit_stderr_ns = -1;   // standard error of the fitted apex time; -1 when the fit was not possible
  int flight_samples = 0;
};

class LiveJumpDetector {
 public:
  explicit LiveJumpDetector(JumpDetectorOptions options = {}) : options_(options) {}
  // One sample; the jump it completes, if any. Samples not later than the previous one, or NaN, are ignored.
  std::optional<JumpEvent> add(int64_t time_ns, double height_m);
  int jumps() const { return jumps_; }

 private:
  struct Sample {
    double t;  // seconds since the first sample
    double h;
  };
  std::optional<double> standing_level(double now) const;
  JumpEvent fit(double landing_t) const;

  JumpDetectorOptions options_;
  std::deque<Sample> samples_;
  std::optional<int64_t> origin_ns_;
  bool in_jump_ = false;
  double standing_ = 0.0, rise_t_ = 0.0;
  std::optional<double> start_peak_t_;
  std::optional<double> group_end_t_;   // landing of the last hop
  double group_standing_ = 0.0;         // standing level before the group's first hop
  double group_peak_m_ = 0.0;           // the group's highest sample so far
  int jumps_ = 0;
};

hiscmsg::sync_event_t to_message(const JumpEvent& event, const std::string& stream, int64_t host_mono_ns);

}  // namespace hisc::sync
