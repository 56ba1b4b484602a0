#pragma once
// A scene of boxes ray-cast by a real OS1-128 calibration at 1024x20, column by column along a known trajectory,
// with an IMU whose samples come from the trajectory's own derivatives: the odometry tests' ground truth.
#include <functional>
#include <random>

#include "odometry/types.hpp"
#include "ouster/frame_assembler.hpp"
#include "ouster/metadata.hpp"
#include "ouster/xyz_lut.hpp"

namespace hisc::odometry::test {

struct Box {
  Vec3 lo, hi;
};

// A room (rays hit its inner walls) with solid boxes in it.
struct World {
  Box room;
  std::vector<Box> boxes;
  double cast(const Vec3& origin, const Vec3& direction) const;  // distance, or +inf
};

World corridor_world(double length_m);  // a 3 m wide corridor with pillars and doorways, along +X
World room_world();                      // a 10 x 8 x 3 m room with furniture

using Trajectory = std::function<Pose(double t)>;  // world_T_sensor at time t, seconds

class SyntheticSensor {
 public:
  SyntheticSensor(const World& world, Trajectory trajectory, uint64_t seed = 1);
  const ouster::SensorInfo& info() const { return info_; }
  // Frame k spans [k / 20, (k + 1) / 20) s; its timestamps count from `clock_start_ns`.
  ouster::LidarFrame frame(int k, double range_noise_m = 0.01) ;
  // The frame with every range cast once at the frame's start pose, new noise each call (a static sensor).
  ouster::LidarFrame static_frame(int k, double range_noise_m = 0.01);
  // IMU samples at 100 Hz in [t0, t1) in the IMU frame, with a small noise.
  struct Imu {
    int64_t time_ns;
    Vec3 accel, gyro;
  };
  std::vector<Imu> imu(double t0, double t1);
  int64_t time_ns(double t) const { return clock_start_ns_ + int64_t(std::llround(t * 1e9)); }
  double frame_end_s(int k) const { return (k + 1) / 20.0 - 1.0 / (20.0 * 1024.0); }
  Pose pose(double t) const { return trajectory_(t); }

 private:
  ouster::LidarFrame empty_frame(int k) const;
  World world_;
  Trajectory trajectory_;
  ouster::SensorInfo info_;
  ouster::XyzLut lut_;
  std::vector<double> static_distance_;
  std::mt19937_64 rng_;
  int64_t clock_start_ns_ = 5'000'000'000;
};

// The head mount: spin axis tilted 45 degrees forward, sensor +X forward-down, +Y left.
Mat3 head_mount_rotation(double yaw);

}  // namespace hisc::odometry::test
