#pragma once
// The error-state Kalman filter between scans (FAST-LIO2's prediction, docs/odometry.md): the state is the sensor's
// pose, velocity and the gyro and accelerometer biases in the gravity-aligned world; the IMU samples propagate it
// and its covariance from one scan end to the next, and every sample's pose is kept for the per-point deskew.
// The registration then updates it with the scan's points (`update`). Without IMU samples it is a
// constant-velocity model with a larger process noise.
#include <vector>

#include "odometry/types.hpp"

namespace hisc::odometry {

// Error-state order: rotation (world, left), position, velocity, gyro bias, accelerometer bias.
using Mat15 = Eigen::Matrix<double, 15, 15>;
using Vec15 = Eigen::Matrix<double, 15, 1>;

struct NavState {
  Mat3 rotation = Mat3::Identity();  // world_R_sensor
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 gyro_bias = Vec3::Zero();   // sensor frame, beyond the bias of the rest estimate
  Vec3 accel_bias = Vec3::Zero();  // sensor frame
  Pose pose() const;
};

struct ImuNoise {
  double gyro = 2e-3;          // rad/s/sqrt(Hz)
  double accel = 0.05;         // m/s^2/sqrt(Hz): the sensor's noise and what a head adds (lever arm, vibration)
  double gyro_bias = 1e-4;     // rad/s^2/sqrt(Hz), random walk
  double accel_bias = 2e-3;    // m/s^3/sqrt(Hz), random walk
  // Errors that grow with the motion (scale, axis misalignment, lever arm, a timing offset, clipping): the
  // noise density grows by this fraction of the dynamic specific force (|f| - g) and of the rate. Measured on the
  // 60 s building / gym captures (ATE): accel 0 / gyro 0: 1.08 / -, 0.05 / 0.02: 0.34 / 11.2 %, 0.05 / 0: 0.22 /
  // 4.8 %, 0.2 / 0.05: 6.8 / 14.1 % (the jumps' landings are what the accel term is for).
  double accel_dynamic = 0.05;
  double gyro_dynamic = 0.0;
  double no_imu_accel = 3.0;   // m/s^2/sqrt(Hz): the constant-velocity model's, without samples
  double no_imu_gyro = 0.5;    // rad/s/sqrt(Hz)
};

// The sensor's poses over a propagation, at its start, every IMU sample and its end.
class PoseTrack {
 public:
  void push(int64_t time_ns, const Mat3& rotation, const Vec3& position);
  Pose at(int64_t time_ns) const;  // interpolated; clamped to the ends
  bool empty() const { return times_.empty(); }

 private:
  std::vector<int64_t> times_;
  std::vector<Eigen::Quaterniond> rotations_;
  std::vector<Vec3> positions_;
};

class ImuFilter {
 public:
  explicit ImuFilter(ImuNoise noise = {}) : noise_(noise) {}
  // Start at `pose` with velocity zero give or take `velocity_sigma`, and small attitude and position uncertainty.
  void reset(const Pose& pose, double velocity_sigma, double accel_bias_sigma, double gyro_bias_sigma);

  // From the current time to `t1`: the samples (sensor frame, bias-corrected by the rest estimate, sorted) in
  // that span drive it; where there are none, the constant-velocity model with `fallback_rate` (sensor frame).
  PoseTrack propagate(const std::vector<ImuMeasurement>& samples, int64_t t0, int64_t t1, const Vec3& fallback_rate);

  // The registration's result: `pose` minimised the points' error plus this filter's prior on the pose, and
  // `information` is the points' 6 x 6 information at it (error coordinates: world rotation, position).
  void update(const Pose& pose, const Mat6& information);
  // The prior's information on the pose (the inverse of the covariance's pose block).
  Mat6 pose_information() const;

  const NavState& state() const { return state_; }
  const Mat15& covariance() const { return covariance_; }
  // Drops the velocity (and its covariance to `sigma`): after divergence or a long gap.
  void reset_velocity(double sigma);

 private:
  void step(const Vec3& gyro, const Vec3& accel, double dt, bool measured);

  ImuNoise noise_;
  NavState state_;
  Mat15 covariance_ = Mat15::Identity();
};

}  // namespace hisc::odometry
