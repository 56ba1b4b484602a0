#include "odometry/odometry.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>

#include "odometry/downsample.hpp"

namespace hisc::odometry {

namespace {

constexpr int64_t kImuKeepNs = 2'000'000'000;
// A motion model error below this is noise, not information for the threshold (as in KISS-ICP).
constexpr double kMinMotionM = 0.05;

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

}  // namespace

Odometry::Odometry(OdometryOptions options, const Mat3& sensor_R_imu)
    : options_(options), imu_(sensor_R_imu), map_(options_.map), registration_voxel_m_(options.registration_voxel_m) {}

Points Odometry::registration_points(const Points& deskewed) {
  std::vector<size_t> kept = voxel_downsample(deskewed, registration_voxel_m_);
  // Confined spaces (a stairwell, a narrow corridor) leave few voxels: a finer grid for this scan, and the
  // next scans start from the adapted size.
  while (int(kept.size()) < options_.min_registration_points &&
         registration_voxel_m_ > options_.min_registration_voxel_m) {
    registration_voxel_m_ = std::max(options_.min_registration_voxel_m, registration_voxel_m_ / std::sqrt(2.0));
    kept = voxel_downsample(deskewed, registration_voxel_m_);
  }
  if (int(kept.size()) > options_.max_registration_points)
    registration_voxel_m_ = std::min(options_.max_registration_voxel_m, registration_voxel_m_ * std::sqrt(2.0));
  Points out;
  out.reserve(kept.size());
  for (size_t i : kept) out.push_back(deskewed[i]);
  return out;
}

double Odometry::threshold() const {
  if (deviation_count_ == 0) return options_.initial_threshold_m;
  const double sigma = std::sqrt(deviation_sum2_ / deviation_count_);
  return std::clamp(3.0 * sigma, options_.min_threshold_m, options_.max_threshold_m);
}

Points Odometry::deskew(const Scan& scan, const PoseTrack& track, const Pose& end) const {
  const Pose end_inverse = end.inverse();
  Points out(scan.points.size());
  float cached_time = 1.0f;
  Pose relative = Pose::Identity();
  for (size_t i = 0; i < scan.points.size(); ++i) {
    const float t = scan.time_s[i];
    if (t != cached_time) {  // points come column by column: one pose per column
      cached_time = t;
      relative = end_inverse * track.at(scan.end_time_ns + int64_t(double(t) * 1e9));
    }
    out[i] = relative * scan.points[i];
  }
  return out;
}

void Odometry::insert(const Points& deskewed, const Pose& pose) {
  const double max2 = options_.map.max_distance_m * options_.map.max_distance_m;
  Points world;
  world.reserve(deskewed.size());
  for (size_t i : voxel_downsample(deskewed, options_.insertion_voxel_m))
    if (deskewed[i].squaredNorm() < max2) world.push_back(pose * deskewed[i]);
  map_.insert(world, scan_index_);
  if (scan_index_ % options_.prune_every_scans == 0) map_.prune(pose.translation());
}

bool Odometry::initialize(const Scan& scan) {
  // The samples before the scan's first column: the wearer stands still before the start, and may set off in it.
  const float first = *std::min_element(scan.time_s.begin(), scan.time_s.end());
  const int64_t start = scan.end_time_ns + int64_t(double(first) * 1e9);
  auto window = imu_.between(start - int64_t(options_.init_window_s * 1e9), start);
  // A recording that begins with this scan has its first samples inside it.
  if (int(window.size()) < options_.min_init_samples)
    window = imu_.between(start - int64_t(options_.init_window_s * 1e9), scan.end_time_ns);
  const auto rest = estimate_rest(window, options_.min_init_samples);
  if (!rest && ++waiting_scans_ < options_.scans_without_imu) return false;
  last_pose_ = Pose::Identity();
  if (rest) {
    has_imu_ = true;
    last_pose_.linear() = Eigen::Quaterniond::FromTwoVectors(rest->mean_accel, Vec3::UnitZ()).toRotationMatrix();
    imu_.set_gyro_bias(rest->gyro_bias);
    gravity_.reset(rest->mean_accel);
  }
  filter_ = ImuFilter(options_.imu);
  // Still at the start: the velocity is zero; else (a recording cut from a drive) it is unknown.
  const double velocity_sigma = rest && rest->at_rest ? 0.01 : options_.unknown_velocity_sigma;
  filter_.reset(last_pose_, velocity_sigma, options_.initial_accel_bias_sigma, options_.initial_gyro_bias_sigma);
  last_time_ns_ = scan.end_time_ns;
  // The start is at rest (or its motion unknown, without IMU): the first scan goes in as measured.
  insert(scan.points, last_pose_);
  initialized_ = true;
  return true;
}

OdometryResult Odometry::add_scan(const Scan& scan) {
  const auto started = std::chrono::steady_clock::now();
  const double cpu_started = thread_cpu_ms();
  OdometryResult out;
  out.frame_id = scan.frame_id;
  out.time_ns = scan.end_time_ns;
  ++scan_index_;
  auto finish = [&]() {
    out.processing_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
    out.cpu_ms = thread_cpu_ms() - cpu_started;
    return out;
  };
  if (scan.end_time_ns == 0 || scan.end_time_ns <= last_time_ns_) {
    out.pose = last_pose_;
    out.state = initialized_ ? TrackingState::lost : TrackingState::initializing;
    return finish();
  }
  if (!initialized_) {
    if (scan.points.empty() || !initialize(scan)) return finish();
    out.pose = last_pose_;
    out.state = TrackingState::tracking;
    out.num_points = int(scan.points.size());
    return finish();
  }

  const double dt = double(scan.end_time_ns - last_time_ns_) * 1e-9;
  const auto samples = imu_.between(last_time_ns_ - 50'000'000, scan.end_time_ns + 50'000'000);
  const PoseTrack track = filter_.propagate(samples, last_time_ns_, scan.end_time_ns, angular_rate_);
  const Pose prediction = filter_.state().pose();

  const Points deskewed = deskew(scan, track, prediction);
  const Points sampled = registration_points(deskewed);
  out.num_points = int(sampled.size());

  const std::optional<Vec3> up =
      options_.gravity_term && gravity_.valid() ? std::optional<Vec3>(gravity_.up()) : std::nullopt;
  const RegistrationResult reg = register_scan(sampled, map_, prediction, filter_.pose_information(), threshold(),
                                               up, options_.registration);
  out.correspondences = reg.correspondences;
  out.fitness = reg.fitness;
  out.degenerate = reg.degenerate;
  out.constraint_ratio = reg.constraint_ratio;
  bool lost = reg.correspondences < options_.min_correspondences;
  if (!lost) filter_.update(reg.pose, reg.information);
  if (filter_.state().velocity.norm() > options_.max_speed_mps) {
    out.diverged = true;
    lost = true;
    filter_.reset_velocity(0.5);
  }
  const Pose pose = filter_.state().pose();

  if (!lost) {
    const Pose deviation = prediction.inverse() * pose;
    const double angle = Eigen::AngleAxisd(deviation.linear()).angle();
    const double d = deviation.translation().norm() + 2.0 * options_.threshold_range_m * std::sin(angle / 2.0);
    if (d > kMinMotionM) {
      deviation_sum2_ += d * d;
      ++deviation_count_;
    }
    angular_rate_ = so3_log(last_pose_.linear().transpose() * pose.linear()) / dt;
  }
  const RotationTrack motion(samples, last_time_ns_, scan.end_time_ns, angular_rate_);
  gravity_.update(motion, imu_.between(last_time_ns_ + 1, scan.end_time_ns));
  last_pose_ = pose;
  last_time_ns_ = scan.end_time_ns;
  if (!lost) insert(deskewed, pose);
  imu_.drop_before(scan.end_time_ns - kImuKeepNs);

  out.pose = pose;
  out.velocity = filter_.state().velocity;
  out.state = lost ? TrackingState::lost : reg.degenerate ? TrackingState::degraded : TrackingState::tracking;
  return finish();
}

}  // namespace hisc::odometry
