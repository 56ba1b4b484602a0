#pragma once
// LiDAR-inertial odometry of one Ouster on a walking head (docs/odometry.md). Feed it IMU samples as they come
// and one Scan per frame (ScanBuilder): an error-state Kalman filter predicts the pose from the gyro and the
// accelerometer, every point is deskewed by its column time along that prediction, the iterated update registers
// the scan point-to-plane against the bounded local map, and the map grows.
// The world frame is gravity-aligned (Z up) with its origin at the sensor's first pose.
#include <deque>
#include <optional>

#include "odometry/imu_filter.hpp"
#include "odometry/imu_track.hpp"
#include "odometry/registration.hpp"
#include "odometry/types.hpp"
#include "odometry/voxel_map.hpp"

namespace hisc::odometry {

// The values of odometry_pose_t's state constants.
enum class TrackingState : int8_t { initializing = 0, tracking = 1, degraded = 2, lost = 3 };

struct OdometryOptions {
  VoxelMapOptions map;
  RegistrationOptions registration;
  // Scan downsampling for registration: the voxel adapts (by factors of sqrt 2) to keep the points in range.
  double registration_voxel_m = 1.0;
  double min_registration_voxel_m = 0.1, max_registration_voxel_m = 1.5;
  int min_registration_points = 1200, max_registration_points = 2500;
  double insertion_voxel_m = 0.1;     // scan downsampling for the map
  double initial_threshold_m = 1.0;   // correspondence distance before the motion model has statistics
  double min_threshold_m = 0.2;
  double max_threshold_m = 2.0;
  double threshold_range_m = 20.0;    // lever arm that turns a rotation error into a distance
  int min_correspondences = 50;
  int prune_every_scans = 10;
  double init_window_s = 0.5;        // IMU samples before the first scan that give gravity and the gyro bias
  int min_init_samples = 5;
  int scans_without_imu = 3;         // then start without gravity (a recording without IMU packets)
  ImuNoise imu;
  double unknown_velocity_sigma = 3.0;     // m/s, at a start that is not at rest
  double initial_accel_bias_sigma = 0.1;   // m/s^2
  double initial_gyro_bias_sigma = 0.005;  // rad/s, beyond the rest estimate
  // The registration's pull of the up axis towards the low-passed specific force. Off: the filter's own
  // accelerometer model keeps the tilt, and on the 60 s building this term cost accuracy (ATE 1.31 % on, 1.08 % off).
  bool gravity_term = false;
  // Faster than this (m/s) is not a person walking or jumping: the filter has diverged; its velocity is dropped.
  double max_speed_mps = 8.0;
};

struct OdometryResult {
  uint32_t frame_id = 0;
  int64_t time_ns = 0;  // the scan's end; 0 when the scan had no column at all
  Pose pose = Pose::Identity();  // world_T_sensor at time_ns
  Vec3 velocity = Vec3::Zero();  // m/s, world
  TrackingState state = TrackingState::initializing;
  int num_points = 0;      // registration points
  int correspondences = 0;
  double fitness = 0.0;
  double processing_ms = 0.0;  // wall time spent in add_scan
  double cpu_ms = 0.0;         // this thread's CPU time in add_scan (what the scan costs on a busy machine)
  bool degenerate = false;
  double constraint_ratio = 0.0;
  bool diverged = false;  // the filter's speed passed max_speed_mps: reported as lost, its velocity dropped
};

class Odometry {
 public:
  explicit Odometry(OdometryOptions options = {}, const Mat3& sensor_R_imu = Mat3::Identity());

  // An IMU sample in the IMU frame (ouster::ImuSample units: m/s^2, rad/s).
  void add_imu(int64_t time_ns, const Vec3& accel, const Vec3& gyro) { imu_.add(time_ns, accel, gyro); }
  OdometryResult add_scan(const Scan& scan);

  bool initialized() const { return initialized_; }
  const VoxelMap& map() const { return map_; }
  const OdometryOptions& options() const { return options_; }

 private:
  bool initialize(const Scan& scan);
  Points registration_points(const Points& deskewed);
  Points deskew(const Scan& scan, const PoseTrack& track, const Pose& end) const;
  double threshold() const;
  void insert(const Points& deskewed, const Pose& pose);

  OdometryOptions options_;
  ImuBuffer imu_;
  VoxelMap map_;
  GravityFilter gravity_;
  ImuFilter filter_;
  bool initialized_ = false;
  bool has_imu_ = false;
  int waiting_scans_ = 0;
  int64_t scan_index_ = 0;
  double registration_voxel_m_;
  int64_t last_time_ns_ = 0;
  Pose last_pose_ = Pose::Identity();
  Vec3 angular_rate_ = Vec3::Zero();  // sensor frame, from the last two poses: the fallback without IMU
  double deviation_sum2_ = 0.0;      // of the motion model, for the adaptive threshold
  int deviation_count_ = 0;
};

}  // namespace hisc::odometry
