#pragma once
// The IMU between scans: a short buffer of samples in the sensor frame, the sensor's rotation integrated from the
// gyro over an interval (prediction and per-column deskew), and the gravity direction in the sensor frame.
#include <deque>
#include <optional>

#include "odometry/types.hpp"

namespace hisc::odometry {

class ImuBuffer {
 public:
  explicit ImuBuffer(const Mat3& sensor_R_imu = Mat3::Identity()) : sensor_R_imu_(sensor_R_imu) {}
  // A sample in the IMU frame; one older than the newest held is dropped (IMU packets arrive in order).
  void add(int64_t time_ns, const Vec3& accel_imu, const Vec3& gyro_imu);
  void drop_before(int64_t time_ns);
  void set_gyro_bias(const Vec3& bias) { gyro_bias_ = bias; }
  const Vec3& gyro_bias() const { return gyro_bias_; }
  bool empty() const { return samples_.empty(); }
  int64_t last_time() const { return samples_.empty() ? 0 : samples_.back().time_ns; }
  // Bias-corrected samples with time in [t0, t1].
  std::vector<ImuMeasurement> between(int64_t t0, int64_t t1) const;

 private:
  Mat3 sensor_R_imu_;
  Vec3 gyro_bias_ = Vec3::Zero();
  std::deque<ImuMeasurement> samples_;
};

// R(t0)^T R(t) of the sensor over [t0, t1]: the gyro interpolated linearly between samples and integrated over
// each sub-interval at its midpoint rate; where no sample is near, `fallback_rate` (rad/s, sensor frame).
class RotationTrack {
 public:
  RotationTrack(const std::vector<ImuMeasurement>& samples, int64_t t0, int64_t t1, const Vec3& fallback_rate);
  Mat3 at(int64_t t) const;
  Mat3 end() const { return rotations_.back().toRotationMatrix(); }
  int64_t t0() const { return times_.front(); }
  int64_t t1() const { return times_.back(); }

 private:
  std::vector<int64_t> times_;
  std::vector<Eigen::Quaterniond> rotations_;
};

// Rest at the start: the mean specific force (the up direction) and the gyro bias, from the samples of the last
// `window_s` when they are still enough (gyro and accel spread small).
struct RestEstimate {
  Vec3 mean_accel = Vec3::Zero();
  Vec3 gyro_bias = Vec3::Zero();
  bool at_rest = false;
};
std::optional<RestEstimate> estimate_rest(const std::vector<ImuMeasurement>& samples, int min_samples);

// The up direction in the sensor frame, low-pass filtered: the old estimate is carried into the new scan's frame
// by the gyro, then blended with the specific force of samples near 1 g (free fall and impacts are skipped).
class GravityFilter {
 public:
  explicit GravityFilter(double time_constant_s = 2.0, double gate_mps2 = 1.0)
      : time_constant_s_(time_constant_s), gate_mps2_(gate_mps2) {}
  void reset(const Vec3& up_in_sensor) { up_ = up_in_sensor.normalized(); }
  bool valid() const { return up_.has_value(); }
  // Moves to the end of `track` and takes in `samples` (sensor frame, times within the track).
  void update(const RotationTrack& track, const std::vector<ImuMeasurement>& samples);
  const Vec3& up() const { return *up_; }

 private:
  double time_constant_s_, gate_mps2_;
  std::optional<Vec3> up_;
};

}  // namespace hisc::odometry
