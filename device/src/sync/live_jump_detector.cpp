#include "sync/live_jump_detector.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

namespace hisc::sync {

std::optional<double> LiveJumpDetector::standing_level(double now) const {
  const double end = now - options_.standing_lag_s, begin = end - options_.standing_window_s;
  if (samples_.empty() || samples_.front().t > begin + 0.5 * options_.standing_window_s) return std::nullopt;
  std::vector<double> h;
  for (const auto& s : samples_)
    if (s.t >= begin && s.t <= end) h.push_back(s.h);
  if (h.size() < 3) return std::nullopt;
  std::nth_element(h.begin(), h.begin() + long(h.size() / 2), h.end());
  return h[h.size() / 2];
}

JumpEvent LiveJumpDetector::fit(double landing_t) const {
  JumpEvent e;
  double peak_t = 0.0, peak_h = -1e300, low = standing_;
  for (const auto& s : samples_) {
    if (s.t < rise_t_ - options_.max_duration_s || s.t > landing_t) continue;
    if (s.h > peak_h) {
      peak_h = s.h;
      peak_t = s.t;
    }
    low = std::min(low, s.h);
  }
  // Flight samples: the contiguous run above the fraction of the apex around the highest sample (a hop just
  // before this one stays out).
  const double cut = standing_ + options_.fit_fraction * (peak_h - standing_);
  std::vector<Sample> window;
  size_t top = 0;
  for (const auto& s : samples_) {
    if (s.t < rise_t_ - options_.max_duration_s || s.t > landing_t) continue;
    if (s.t == peak_t) top = window.size();
    window.push_back(s);
  }
  size_t first = top, last = top;
  while (first > 0 && window[first - 1].h >= cut) --first;
  while (last + 1 < window.size() && window[last + 1].h >= cut) ++last;
  const std::vector<Sample> flight(window.begin() + long(first), window.begin() + long(last) + 1);
  double apex_t = peak_t, apex_h = peak_h;
  if (flight.size() >= 3) {
    Eigen::MatrixXd x(flight.size(), 3);
    Eigen::VectorXd y(flight.size());
    for (size_t i = 0; i < flight.size(); ++i) {
      const double u = flight[i].t - peak_t;  // centred for conditioning
      x.row(long(i)) << u * u, u, 1.0;
      y(long(i)) = flight[i].h;
    }
    const Eigen::Matrix3d normal = x.transpose() * x;
    const Eigen::Vector3d c = normal.ldlt().solve(x.transpose() * y);
    const double vertex = -c(1) / (2.0 * c(0));
    if (c(0) < 0.0 && std::abs(vertex) <= flight.back().t - flight.front().t) {
      apex_t = peak_t + vertex;
      apex_h = c(2) - c(1) * c(1) / (4.0 * c(0));
      if (flight.size() > 3) {
        const double s2 = (y - x * c).squaredNorm() / double(flight.size() - 3);
        const Eigen::Matrix3d cov = s2 * normal.inverse();
        const Eigen::Vector3d g(c(1) / (2.0 * c(0) * c(0)), -1.0 / (2.0 * c(0)), 0.0);
        e.fit_stderr_ns = std::sqrt(std::max(0.0, g.dot(cov * g))) * 1e9;
      }
    }
  }
  e.peak_time_ns = *origin_ns_ + int64_t(std::llround(apex_t * 1e9));
  e.peak_height_m = apex_h - standing_;
  e.prominence_m = apex_h - low;
  e.highest_sample_m = peak_h;
  e.flight_samples = int(flight.size());
  return e;
}

std::optional<JumpEvent> LiveJumpDetector::add(int64_t time_ns, double height_m) {
  if (!std::isfinite(height_m)) return std::nullopt;
  if (!origin_ns_) origin_ns_ = time_ns;
  const double t = double(time_ns - *origin_ns_) * 1e-9;
  if (!samples_.empty() && t <= samples_.back().t) return std::nullopt;
  samples_.push_back({t, height_m});
  const double keep = options_.standing_lag_s + options_.standing_window_s + 2.0 * options_.max_duration_s + 1.0;
  while (samples_.front().t < t - keep) samples_.pop_front();

  if (!in_jump_) {
    const auto level = standing_level(t);
    if (level && height_m - *level > options_.rise_m) {
      in_jump_ = true;
      standing_ = *level;
      rise_t_ = t;
    }
    return std::nullopt;
  }
  if (t - rise_t_ > options_.max_duration_s) {
    in_jump_ = false;  // up too long: stairs, standing up, not a jump
    return std::nullopt;
  }
  if (height_m - standing_ > options_.landed_m) return std::nullopt;
  in_jump_ = false;
  JumpEvent e = fit(t);
  const double apex_t = double(e.peak_time_ns - *origin_ns_) * 1e-9;
  // Hops in quick succession are one sync jump whose apex is the highest: a lower hop of the group is not
  // reported, a higher one is reported again (it replaces the earlier event of its kind). Hops are compared by
  // their highest samples: hops a few millimetres apart are ranked as measured, where the parabolas, fitted to
  // a hips or head path that is not quite ballistic, can swap them.
  const bool same_group = group_end_t_ && rise_t_ - *group_end_t_ < options_.group_gap_s;
  group_end_t_ = t;
  if (!same_group) group_standing_ = standing_;
  if (same_group && e.highest_sample_m <= group_peak_m_) return std::nullopt;
  group_peak_m_ = e.highest_sample_m;
  e.peak_height_m += standing_ - group_standing_;  // above the standing level before the first hop
  if (start_peak_t_ && apex_t - *start_peak_t_ >= options_.end_after_s) {
    e.kind = JumpKind::end;
  } else {
    e.kind = JumpKind::start;
    if (!same_group || !start_peak_t_) start_peak_t_ = apex_t;
  }
  ++jumps_;
  return e;
}

hiscmsg::sync_event_t to_message(const JumpEvent& event, const std::string& stream, int64_t host_mono_ns) {
  hiscmsg::sync_event_t m;
  m.host_mono_ns = host_mono_ns;
  m.stream = stream;
  m.kind = int8_t(event.kind);
  m.peak_time_ns = event.peak_time_ns;
  m.peak_height = event.peak_height_m;
  m.prominence = event.prominence_m;
  m.fit_stderr_ns = event.fit_stderr_ns;
  return m;
}

}  // namespace hisc::sync
