#include "odometry/imu_filter.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace hisc::odometry {

namespace {

// Nearer than this to a sample, the IMU drives the step; farther, the constant-velocity model.
constexpr int64_t kMaxGapNs = 50'000'000;
const Vec3 kGravityWorld(0.0, 0.0, -kGravity);

// The sample interpolated linearly at t, if one is within kMaxGapNs.
bool measurement_at(const std::vector<ImuMeasurement>& s, int64_t t, Vec3& gyro, Vec3& accel) {
  if (s.empty()) return false;
  auto it = std::lower_bound(s.begin(), s.end(), t, [](const ImuMeasurement& m, int64_t x) { return m.time_ns < x; });
  const ImuMeasurement* only = nullptr;
  if (it == s.begin()) only = &*it;
  if (it == s.end()) only = &s.back();
  if (only) {
    if (std::abs(only->time_ns - t) > kMaxGapNs) return false;
    gyro = only->gyro;
    accel = only->accel;
    return true;
  }
  const auto& a = *(it - 1);
  const auto& b = *it;
  if (b.time_ns - a.time_ns > 2 * kMaxGapNs) return false;
  const double u = double(t - a.time_ns) / double(b.time_ns - a.time_ns);
  gyro = (1.0 - u) * a.gyro + u * b.gyro;
  accel = (1.0 - u) * a.accel + u * b.accel;
  return true;
}

}  // namespace

Pose NavState::pose() const {
  Pose p = Pose::Identity();
  p.linear() = rotation;
  p.translation() = position;
  return p;
}

void PoseTrack::push(int64_t time_ns, const Mat3& rotation, const Vec3& position) {
  times_.push_back(time_ns);
  rotations_.emplace_back(rotation);
  positions_.push_back(position);
}

Pose PoseTrack::at(int64_t t) const {
  Pose p = Pose::Identity();
  size_t k = size_t(std::upper_bound(times_.begin(), times_.end(), t) - times_.begin());
  if (k == 0 || k == times_.size()) {
    const size_t i = k == 0 ? 0 : times_.size() - 1;
    p.linear() = rotations_[i].toRotationMatrix();
    p.translation() = positions_[i];
    return p;
  }
  const double u = double(t - times_[k - 1]) / double(times_[k] - times_[k - 1]);
  p.linear() = rotations_[k - 1].slerp(u, rotations_[k]).toRotationMatrix();
  p.translation() = (1.0 - u) * positions_[k - 1] + u * positions_[k];
  return p;
}

void ImuFilter::reset(const Pose& pose, double velocity_sigma, double accel_bias_sigma, double gyro_bias_sigma) {
  state_ = NavState{};
  state_.rotation = pose.linear();
  state_.position = pose.translation();
  covariance_.setZero();
  covariance_.block<3, 3>(0, 0) = Mat3::Identity() * 1e-6;
  covariance_.block<3, 3>(3, 3) = Mat3::Identity() * 1e-6;
  covariance_.block<3, 3>(6, 6) = Mat3::Identity() * velocity_sigma * velocity_sigma;
  covariance_.block<3, 3>(9, 9) = Mat3::Identity() * gyro_bias_sigma * gyro_bias_sigma;
  covariance_.block<3, 3>(12, 12) = Mat3::Identity() * accel_bias_sigma * accel_bias_sigma;
}

void ImuFilter::step(const Vec3& gyro, const Vec3& accel, double dt, bool measured) {
  const Mat3 r = state_.rotation;
  const Vec3 w = measured ? Vec3(gyro - state_.gyro_bias) : gyro;
  const Vec3 a = accel - state_.accel_bias;
  const Vec3 acceleration = measured ? Vec3(r * a + kGravityWorld) : Vec3::Zero();
  Mat15 f = Mat15::Identity();
  f.block<3, 3>(3, 6) = Mat3::Identity() * dt;
  if (measured) {
    f.block<3, 3>(0, 9) = -r * dt;
    f.block<3, 3>(6, 0) = -skew(r * a) * dt;
    f.block<3, 3>(6, 12) = -r * dt;
  }
  const double accel_dynamic = noise_.accel_dynamic * std::abs(a.norm() - kGravity);
  const double gyro_dynamic = noise_.gyro_dynamic * w.norm();
  const double gyro_var = measured ? noise_.gyro * noise_.gyro + gyro_dynamic * gyro_dynamic
                                   : noise_.no_imu_gyro * noise_.no_imu_gyro;
  const double accel_var = measured ? noise_.accel * noise_.accel + accel_dynamic * accel_dynamic
                                    : noise_.no_imu_accel * noise_.no_imu_accel;
  covariance_ = f * covariance_ * f.transpose();
  covariance_.block<3, 3>(0, 0).diagonal().array() += gyro_var * dt;
  covariance_.block<3, 3>(6, 6).diagonal().array() += accel_var * dt;
  covariance_.block<3, 3>(9, 9).diagonal().array() += noise_.gyro_bias * noise_.gyro_bias * dt;
  covariance_.block<3, 3>(12, 12).diagonal().array() += noise_.accel_bias * noise_.accel_bias * dt;
  state_.position += state_.velocity * dt + 0.5 * acceleration * dt * dt;
  state_.velocity += acceleration * dt;
  state_.rotation = r * so3_exp(w * dt);
}

PoseTrack ImuFilter::propagate(const std::vector<ImuMeasurement>& samples, int64_t t0, int64_t t1,
                               const Vec3& fallback_rate) {
  std::vector<int64_t> times{t0};
  for (const auto& s : samples)
    if (s.time_ns > t0 && s.time_ns < t1) times.push_back(s.time_ns);
  if (t1 > t0) times.push_back(t1);
  PoseTrack track;
  track.push(t0, state_.rotation, state_.position);
  for (size_t k = 1; k < times.size(); ++k) {
    const double dt = double(times[k] - times[k - 1]) * 1e-9;
    Vec3 gyro = fallback_rate, accel = Vec3::Zero();
    const bool measured = measurement_at(samples, times[k - 1] + (times[k] - times[k - 1]) / 2, gyro, accel);
    step(measured ? gyro : fallback_rate, accel, dt, measured);
    track.push(times[k], state_.rotation, state_.position);
  }
  return track;
}

Mat6 ImuFilter::pose_information() const {
  return covariance_.topLeftCorner<6, 6>().ldlt().solve(Mat6::Identity());
}

void ImuFilter::update(const Pose& pose, const Mat6& information) {
  Vec6 delta;
  delta.head<3>() = so3_log(pose.linear() * state_.rotation.transpose());
  delta.tail<3>() = pose.translation() - state_.position;
  const Mat6 pose_cov = covariance_.topLeftCorner<6, 6>();
  const Eigen::Matrix<double, 9, 1> rest =
      covariance_.bottomLeftCorner<9, 6>() * pose_cov.ldlt().solve(delta);
  state_.rotation = pose.linear();
  state_.position = pose.translation();
  state_.velocity += rest.segment<3>(0);
  state_.gyro_bias += rest.segment<3>(3);
  state_.accel_bias += rest.segment<3>(6);
  // P - P H^T (H P H^T + I^-1)^-1 H P with H selecting the pose, without inverting the (maybe singular) I.
  const Mat6 gain = (Mat6::Identity() + information * pose_cov).partialPivLu().solve(information);
  const Mat15 updated = covariance_ - covariance_.leftCols<6>() * gain * covariance_.topRows<6>();
  covariance_ = 0.5 * (updated + updated.transpose());
}

void ImuFilter::reset_velocity(double sigma) {
  state_.velocity.setZero();
  covariance_.block<3, 15>(6, 0).setZero();
  covariance_.block<15, 3>(0, 6).setZero();
  covariance_.block<3, 3>(6, 6) = Mat3::Identity() * sigma * sigma;
}

}  // namespace hisc::odometry
