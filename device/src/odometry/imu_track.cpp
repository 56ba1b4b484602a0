#include "odometry/imu_track.hpp"

#include <algorithm>
#include <cmath>

namespace hisc::odometry {

void ImuBuffer::add(int64_t time_ns, const Vec3& accel_imu, const Vec3& gyro_imu) {
  if (!samples_.empty() && time_ns <= samples_.back().time_ns) return;
  samples_.push_back({time_ns, sensor_R_imu_ * accel_imu, sensor_R_imu_ * gyro_imu});
}

void ImuBuffer::drop_before(int64_t time_ns) {
  while (samples_.size() > 2 && samples_[1].time_ns < time_ns) samples_.pop_front();
}

std::vector<ImuMeasurement> ImuBuffer::between(int64_t t0, int64_t t1) const {
  std::vector<ImuMeasurement> out;
  for (const auto& s : samples_) {
    if (s.time_ns < t0) continue;
    if (s.time_ns > t1) break;
    out.push_back({s.time_ns, s.accel, s.gyro - gyro_bias_});
  }
  return out;
}

namespace {

// Nearer than this to a sample, its rate is used; farther, the fallback.
constexpr int64_t kMaxGapNs = 50'000'000;

Vec3 rate_at(const std::vector<ImuMeasurement>& s, int64_t t, const Vec3& fallback) {
  if (s.empty()) return fallback;
  auto it = std::lower_bound(s.begin(), s.end(), t, [](const ImuMeasurement& m, int64_t x) { return m.time_ns < x; });
  if (it == s.begin()) return t + kMaxGapNs >= it->time_ns ? it->gyro : fallback;
  if (it == s.end()) return t - kMaxGapNs <= s.back().time_ns ? s.back().gyro : fallback;
  const auto& a = *(it - 1);
  const auto& b = *it;
  const double u = double(t - a.time_ns) / double(b.time_ns - a.time_ns);
  return (1.0 - u) * a.gyro + u * b.gyro;
}

}  // namespace

RotationTrack::RotationTrack(const std::vector<ImuMeasurement>& samples, int64_t t0, int64_t t1,
                             const Vec3& fallback_rate) {
  times_.push_back(t0);
  for (const auto& s : samples)
    if (s.time_ns > t0 && s.time_ns < t1) times_.push_back(s.time_ns);
  if (t1 > t0) times_.push_back(t1);
  rotations_.push_back(Eigen::Quaterniond::Identity());
  for (size_t k = 1; k < times_.size(); ++k) {
    const double dt = double(times_[k] - times_[k - 1]) * 1e-9;
    const Vec3 w = rate_at(samples, times_[k - 1] + (times_[k] - times_[k - 1]) / 2, fallback_rate);
    rotations_.push_back((rotations_.back() * Eigen::Quaterniond(so3_exp(w * dt))).normalized());
  }
}

Mat3 RotationTrack::at(int64_t t) const {
  if (t <= times_.front()) return Mat3::Identity();
  if (t >= times_.back()) return end();
  const size_t k = size_t(std::upper_bound(times_.begin(), times_.end(), t) - times_.begin());
  const double u = double(t - times_[k - 1]) / double(times_[k] - times_[k - 1]);
  return rotations_[k - 1].slerp(u, rotations_[k]).toRotationMatrix();
}

std::optional<RestEstimate> estimate_rest(const std::vector<ImuMeasurement>& samples, int min_samples) {
  if (int(samples.size()) < min_samples) return std::nullopt;
  RestEstimate e;
  for (const auto& s : samples) {
    e.mean_accel += s.accel;
    e.gyro_bias += s.gyro;
  }
  e.mean_accel /= double(samples.size());
  e.gyro_bias /= double(samples.size());
  double accel_spread = 0, gyro_spread = 0;
  for (const auto& s : samples) {
    accel_spread = std::max(accel_spread, (s.accel - e.mean_accel).norm());
    gyro_spread = std::max(gyro_spread, (s.gyro - e.gyro_bias).norm());
  }
  // Still: the specific force stays within 0.3 m/s^2 and the rate within 0.05 rad/s of their means.
  e.at_rest = accel_spread < 0.3 && gyro_spread < 0.05 && std::abs(e.mean_accel.norm() - kGravity) < 0.5;
  if (!e.at_rest) e.gyro_bias.setZero();
  return e;
}

void GravityFilter::update(const RotationTrack& track, const std::vector<ImuMeasurement>& samples) {
  if (!up_) return;
  const Mat3 end_R_start = track.end().transpose();
  Vec3 up = end_R_start * *up_;
  int64_t previous = track.t0();
  for (const auto& s : samples) {
    if (std::abs(s.accel.norm() - kGravity) > gate_mps2_) continue;
    const double alpha = std::min(1.0, double(s.time_ns - previous) * 1e-9 / time_constant_s_);
    previous = s.time_ns;
    const Vec3 f = end_R_start * track.at(s.time_ns) * s.accel;
    up = ((1.0 - alpha) * up + alpha * f.normalized()).normalized();
  }
  up_ = up;
}

}  // namespace hisc::odometry
