#pragma once
// Small typed aliases shared by the odometry files, and the SO(3) helpers they need.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

namespace hisc::odometry {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Pose = Eigen::Isometry3d;
using Points = std::vector<Vec3>;

// One LiDAR sweep as registration wants it: points in the sensor frame as measured (not yet deskewed) and each
// point's firing time relative to the end of the scan.
struct Scan {
  uint32_t frame_id = 0;
  int64_t end_time_ns = 0;   // sensor clock: the nominal firing time of the frame's last column
  Points points;
  std::vector<float> time_s;  // per point, seconds relative to end_time_ns (<= 0)
};

// One IMU sample in the LiDAR sensor frame, SI units.
struct ImuMeasurement {
  int64_t time_ns = 0;
  Vec3 accel = Vec3::Zero();  // specific force, m/s^2
  Vec3 gyro = Vec3::Zero();   // rad/s
};

inline Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

inline Mat3 so3_exp(const Vec3& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Mat3::Identity() + skew(w);
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

inline Vec3 so3_log(const Mat3& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

constexpr double kGravity = 9.80665;

}  // namespace hisc::odometry
