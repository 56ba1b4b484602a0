// The odometry on synthetic scans with known truth: standing still, a straight 50 m walk down a corridor, damaged
// input, a sync jump.
#include <gtest/gtest.h>

#include <cmath>

#include "odometry/odometry.hpp"
#include "odometry/scan_builder.hpp"
#include "sync/live_jump_detector.hpp"
#include "synthetic_world.hpp"

using namespace hisc;
using namespace hisc::odometry;
using namespace hisc::odometry::test;

namespace {

struct Trace {
  std::vector<OdometryResult> results;
  std::vector<Pose> truth;  // at each result's time
};

enum class FrameKind { moving, static_sensor };

// Frames 0..n-1 with the IMU fed up to each frame's end (and 1 s of it before the first, for gravity).
// `damage(k, frame)` may edit a frame or return false to drop it.
Trace track(SyntheticSensor& sensor, int frames, FrameKind kind,
        const std::function<bool(int, ouster::LidarFrame&)>& damage = {}) {
  Trace out;
  const ScanBuilder builder(sensor.info());
  Odometry odometry({}, sensor.info().imu_to_sensor_transform.topLeftCorner<3, 3>());
  double fed_until = -1.0;
  for (int k = 0; k < frames; ++k) {
    const double end = sensor.frame_end_s(k);
    for (const auto& s : sensor.imu(fed_until, end + 1e-6)) odometry.add_imu(s.time_ns, s.accel, s.gyro);
    fed_until = end + 1e-6;
    ouster::LidarFrame frame = kind == FrameKind::static_sensor ? sensor.static_frame(k) : sensor.frame(k);
    if (damage && !damage(k, frame)) continue;
    const OdometryResult r = odometry.add_scan(builder.build(frame));
    if (r.state == TrackingState::initializing || r.time_ns == 0) continue;
    out.results.push_back(r);
    out.truth.push_back(sensor.pose(end));
  }
  return out;
}

// The estimated motion since the first pose against the true one, in the first sensor frame.
double end_error(const Trace& run) {
  const Pose est = run.results.front().pose.inverse() * run.results.back().pose;
  const Pose truth = run.truth.front().inverse() * run.truth.back();
  return (est.translation() - truth.translation()).norm();
}

Pose standing_pose() {
  Pose p = Pose::Identity();
  p.linear() = head_mount_rotation(0.3);
  p.translation() = Vec3(0.2, 0.5, 1.7);
  return p;
}

}  // namespace

TEST(Odometry, StandingStillDriftsLessThanOneCentimetreOver60s) {
  SyntheticSensor sensor(room_world(), [](double) { return standing_pose(); });
  const Trace r = track(sensor, 1200, FrameKind::static_sensor);
  ASSERT_GE(r.results.size(), 1190u);
  double worst = 0.0, worst_angle = 0.0;
  for (const auto& result : r.results) {
    EXPECT_NE(result.state, TrackingState::lost);
    const Pose d = r.results.front().pose.inverse() * result.pose;
    worst = std::max(worst, d.translation().norm());
    worst_angle = std::max(worst_angle, Eigen::AngleAxisd(d.linear()).angle());
  }
  EXPECT_LT(worst, 0.01);
  EXPECT_LT(worst_angle, 0.3 * M_PI / 180.0);  // measured 0.2 deg: the gyro noise the prior lets through
  // Gravity-aligned: the world's Z is the true up.
  const Vec3 up_in_sensor = r.results.back().pose.linear().transpose() * Vec3::UnitZ();
  const Vec3 true_up = standing_pose().linear().transpose() * Vec3::UnitZ();
  EXPECT_LT(std::acos(std::min(1.0, up_in_sensor.dot(true_up))), 0.2 * M_PI / 180.0);
}

// The corridor holds its length only in the pillars' faces, and its walls' and floor's planes are seen at grazing
// angles: a small bias in which points are kept, or a point matched past a young surface, turns into metres here.
TEST(Odometry, StraightWalkOf50mEndsWithinHalfAPercentOfItsLength) {
  constexpr double stand = 1.0, speed = 1.4, ramp = 1.0, length = 50.0;
  // Standing for a second (the capture's start), then walking: a smooth start, then steady pace with the head's
  // bob, sway and yaw of a gait at 1.8 steps/s.
  auto trajectory = [](double t) {
    const double u = std::max(0.0, t - stand);
    const double x = u < ramp ? speed * u * u / (2 * ramp) : speed * (u - ramp / 2);
    const double gait = 2 * M_PI * 0.9 * u, fade = std::min(1.0, u / ramp);
    Pose p = Pose::Identity();
    p.linear() = head_mount_rotation(fade * 0.05 * std::sin(gait)) *
                 Eigen::AngleAxisd(fade * 0.03 * std::sin(2 * gait), Vec3::UnitY()).toRotationMatrix();
    p.translation() = Vec3(x, fade * 0.03 * std::sin(gait), 1.7 + fade * 0.025 * std::sin(2 * gait));
    return p;
  };
  SyntheticSensor sensor(corridor_world(length + 4.0), trajectory);
  const int frames = int(std::ceil((stand + length / speed + ramp / 2) * 20.0));
  const Trace r = track(sensor, frames, FrameKind::moving);
  const double walked = (r.truth.back().translation() - r.truth.front().translation()).norm();
  ASSERT_GT(walked, length - 0.2);
  for (const auto& result : r.results) EXPECT_NE(result.state, TrackingState::lost);
  EXPECT_LT(end_error(r), 0.005 * walked);
}

TEST(Odometry, EmptyScanAndLostPacketsDoNotBreakTracking) {
  // Walking slowly round the room.
  auto trajectory = [](double t) {
    const double u = std::max(0.0, t), a = 0.25 * (u < 1.0 ? u * u / 2 : u - 0.5);
    Pose p = Pose::Identity();
    p.linear() = head_mount_rotation(a);
    p.translation() = Vec3(1.5 * std::sin(a), 1.5 * (1 - std::cos(a)), 1.7);
    return p;
  };
  SyntheticSensor sensor(room_world(), trajectory);
  const Trace r = track(sensor, 200, FrameKind::moving, [](int k, ouster::LidarFrame& f) {
    if (k == 60) std::fill(f.range.begin(), f.range.end(), 0u);  // no valid point
    if (k >= 80 && k <= 82) return false;                          // three frames lost
    if (k == 100 || k == 120) {                                    // bursts of lost packets
      const int first = k == 100 ? 300 : 0, last = k == 100 ? 700 : 511;
      for (int c = first; c <= last; ++c) {
        f.timestamp[c] = 0;
        for (int row = 0; row < f.height; ++row) f.range[size_t(row) * f.width + c] = 0;
      }
    }
    return true;
  });
  ASSERT_EQ(r.results.size(), 197u);
  int lost = 0;
  for (const auto& result : r.results) lost += result.state == TrackingState::lost;
  EXPECT_LE(lost, 1);  // the empty scan itself
  EXPECT_EQ(r.results.back().state, TrackingState::tracking);
  EXPECT_LT(end_error(r), 0.03);
}

TEST(Odometry, SyncJumpOnTheLidarHeightIsDetectedWithin50msOfItsApex) {
  constexpr double takeoff = 3.0, height = 0.2;
  const double flight = 2.0 * std::sqrt(2.0 * height / kGravity), apex = takeoff + flight / 2;
  auto trajectory = [&](double t) {
    Pose p = standing_pose();
    if (t > takeoff && t < takeoff + flight) {
      const double u = t - apex;
      p.translation().z() += height - 0.5 * kGravity * u * u;
    }
    return p;
  };
  SyntheticSensor sensor(room_world(), trajectory);
  const Trace r = track(sensor, 120, FrameKind::moving);
  sync::LiveJumpDetector detector;
  std::vector<sync::JumpEvent> events;
  for (const auto& result : r.results)
    if (auto e = detector.add(result.time_ns, result.pose.translation().z())) events.push_back(*e);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].kind, sync::JumpKind::start);
  EXPECT_NEAR(double(events[0].peak_time_ns - sensor.time_ns(apex)) * 1e-9, 0.0, 0.05);
  EXPECT_NEAR(events[0].peak_height_m, height, 0.05);  // a free parabola through ~6 samples at 20 Hz
}
