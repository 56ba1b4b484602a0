#include "synthetic_world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hisc::odometry::test {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Entry distance of a ray into a solid box (slab test), +inf on a miss.
double enter(const Box& b, const Vec3& o, const Vec3& d) {
  double t0 = 0.0, t1 = kInf;
  for (int a = 0; a < 3; ++a) {
    const double inv = 1.0 / d(a);
    double near = (b.lo(a) - o(a)) * inv, far = (b.hi(a) - o(a)) * inv;
    if (near > far) std::swap(near, far);
    t0 = std::max(t0, near);
    t1 = std::min(t1, far);
    if (t0 > t1) return kInf;
  }
  return t0 > 0.0 ? t0 : kInf;
}

// Exit distance from inside a box: where the ray meets the room's walls.
double leave(const Box& b, const Vec3& o, const Vec3& d) {
  double t = kInf;
  for (int a = 0; a < 3; ++a) {
    if (d(a) > 0) t = std::min(t, (b.hi(a) - o(a)) / d(a));
    if (d(a) < 0) t = std::min(t, (b.lo(a) - o(a)) / d(a));
  }
  return t;
}

}  // namespace

double World::cast(const Vec3& o, const Vec3& d) const {
  double t = leave(room, o, d);
  for (const Box& b : boxes) t = std::min(t, enter(b, o, d));
  return t;
}

World corridor_world(double length_m) {
  World w;
  w.room = {Vec3(-5, -1.5, 0), Vec3(length_m + 5, 1.5, 3.0)};
  // Pillars on alternating walls every 3 m and door recesses between them: the corridor's length is seen only
  // in these (and in the far walls), as in a real hallway.
  for (int k = 0; k * 3.0 < length_m + 5; ++k) {
    const double x = -3.0 + 3.0 * k + 0.4 * std::sin(k * 1.7);
    const double side = (k % 2) ? 1.0 : -1.0;
    w.boxes.push_back({Vec3(x, side > 0 ? 1.2 : -1.5, 0), Vec3(x + 0.4, side > 0 ? 1.5 : -1.2, 3.0)});
    if (k % 3 == 0) w.boxes.push_back({Vec3(x + 1.2, -1.5, 0), Vec3(x + 1.6, -1.1, 0.9 + 0.1 * (k % 4))});
  }
  return w;
}

World room_world() {
  World w;
  w.room = {Vec3(-4, -3, 0), Vec3(6, 5, 3.0)};
  w.boxes = {{Vec3(1, 1, 0), Vec3(2, 1.8, 0.8)},      {Vec3(-3, 3, 0), Vec3(-2.2, 4.5, 1.8)},
             {Vec3(3, -2.5, 0), Vec3(5.5, -1.5, 0.75)}, {Vec3(4.5, 2, 0), Vec3(5.2, 2.6, 2.2)},
             {Vec3(-1, -2.8, 1.0), Vec3(0.5, -2.6, 2.0)}};
  return w;
}

Mat3 head_mount_rotation(double yaw) {
  // Sensor axes in a level head frame (x forward, y left, z up): +X forward pitched down 45 deg, +Z leaning
  // forward, as common/config/rig.json's mount.
  const double c = std::sqrt(0.5);
  Mat3 head_R_sensor;
  head_R_sensor.col(0) = Vec3(c, 0, -c);
  head_R_sensor.col(1) = Vec3(0, 1, 0);
  head_R_sensor.col(2) = Vec3(c, 0, c);
  return Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix() * head_R_sensor;
}

SyntheticSensor::SyntheticSensor(const World& world, Trajectory trajectory, uint64_t seed)
    : world_(world), trajectory_(std::move(trajectory)), rng_(seed) {
  info_ = ouster::load_metadata(std::string(HISC_SOURCE_DIR) + "/common/config/ouster_os1_128.json");
  info_.format.columns_per_frame = 1024;
  info_.fps = 20;
  lut_ = ouster::make_xyz_lut(info_);
}

ouster::LidarFrame SyntheticSensor::empty_frame(int k) const {
  ouster::LidarFrame f;
  f.frame_id = uint32_t(k);
  f.width = 1024;
  f.height = info_.format.pixels_per_column;
  f.range.assign(size_t(f.width) * f.height, 0);
  f.timestamp.resize(f.width);
  f.measurement_id.resize(f.width);
  f.status.assign(f.width, 0xFFFFFFFFu);
  for (int c = 0; c < f.width; ++c) {
    f.timestamp[c] = uint64_t(time_ns(k / 20.0 + c / (20.0 * 1024.0)));
    f.measurement_id[c] = uint16_t(c);
  }
  f.complete = true;
  return f;
}

ouster::LidarFrame SyntheticSensor::frame(int k, double noise) {
  ouster::LidarFrame f = empty_frame(k);
  std::normal_distribution<double> gauss(0.0, noise);
  for (int c = 0; c < f.width; ++c) {
    const Pose pose = trajectory_(k / 20.0 + c / (20.0 * 1024.0));
    for (int r = 0; r < f.height; ++r) {
      const size_t i = size_t(r) * f.width + c;
      const Vec3 o(lut_.offset[3 * i], lut_.offset[3 * i + 1], lut_.offset[3 * i + 2]);
      const Vec3 u = Vec3(lut_.direction[3 * i], lut_.direction[3 * i + 1], lut_.direction[3 * i + 2]) * 1000.0;
      const double s = world_.cast(pose * o, pose.linear() * u);
      if (!std::isfinite(s) || s < 0.5 || s > 100.0) continue;
      f.range[i] = uint32_t(std::max(1.0, std::round((s + gauss(rng_)) * 1000.0)));
    }
  }
  return f;
}

ouster::LidarFrame SyntheticSensor::static_frame(int k, double noise) {
  ouster::LidarFrame f = empty_frame(k);
  if (static_distance_.empty()) {
    const Pose pose = trajectory_(0.0);
    static_distance_.resize(f.range.size());
    for (size_t i = 0; i < f.range.size(); ++i) {
      const Vec3 o(lut_.offset[3 * i], lut_.offset[3 * i + 1], lut_.offset[3 * i + 2]);
      const Vec3 u = Vec3(lut_.direction[3 * i], lut_.direction[3 * i + 1], lut_.direction[3 * i + 2]) * 1000.0;
      static_distance_[i] = world_.cast(pose * o, pose.linear() * u);
    }
  }
  std::normal_distribution<double> gauss(0.0, noise);
  for (size_t i = 0; i < f.range.size(); ++i) {
    const double s = static_distance_[i];
    if (!std::isfinite(s) || s < 0.5 || s > 100.0) continue;
    f.range[i] = uint32_t(std::max(1.0, std::round((s + gauss(rng_)) * 1000.0)));
  }
  return f;
}

std::vector<SyntheticSensor::Imu> SyntheticSensor::imu(double t0, double t1) {
  std::vector<Imu> out;
  std::normal_distribution<double> accel_noise(0.0, 0.02), gyro_noise(0.0, 0.002);
  const Mat3 sensor_R_imu = info_.imu_to_sensor_transform.topLeftCorner<3, 3>();
  // Over one sample period either side, as a real IMU's band limit: the second difference is the acceleration
  // averaged with a triangle weight, so a kink of the trajectory (a takeoff) is felt as the impulse it is.
  const double h = 1e-2;
  for (int64_t n = int64_t(std::ceil(t0 * 100.0)); n < int64_t(std::ceil(t1 * 100.0)); ++n) {
    const double t = n / 100.0;
    const Pose a = trajectory_(t - h), b = trajectory_(t), c = trajectory_(t + h);
    const Vec3 accel_world = (c.translation() - 2.0 * b.translation() + a.translation()) / (h * h);
    const Vec3 gyro_sensor = so3_log(a.linear().transpose() * c.linear()) / (2.0 * h);
    const Vec3 specific_sensor = b.linear().transpose() * (accel_world + Vec3(0, 0, kGravity));
    Imu s;
    s.time_ns = time_ns(t);
    s.accel = sensor_R_imu.transpose() * specific_sensor + Vec3(accel_noise(rng_), accel_noise(rng_), accel_noise(rng_));
    s.gyro = sensor_R_imu.transpose() * gyro_sensor + Vec3(gyro_noise(rng_), gyro_noise(rng_), gyro_noise(rng_));
    out.push_back(s);
  }
  return out;
}

}  // namespace hisc::odometry::test
