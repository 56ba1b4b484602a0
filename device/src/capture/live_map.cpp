#include "capture/live_map.hpp"

#include <algorithm>
#include <cmath>

namespace hisc::capture {

namespace {

int64_t pack(int32_t ix, int32_t iy) { return (int64_t(ix) << 32) | int64_t(uint32_t(iy)); }

// Centimetres are plenty for a phone's top view, and keep the JSON short.
double cm(double v) { return std::round(v * 100.0) / 100.0; }

nlohmann::json xy_list(const std::vector<float>& xy, size_t max_points) {
  const size_t points = xy.size() / 2;
  const size_t stride = std::max<size_t>(1, (points + max_points - 1) / max_points);
  nlohmann::json out = nlohmann::json::array();
  for (size_t i = 0; i < points; i += stride) {
    out.push_back(cm(xy[2 * i]));
    out.push_back(cm(xy[2 * i + 1]));
  }
  // The newest pose always ends the trajectory, whatever the stride.
  if (points > 0 && (points - 1) % stride != 0) {
    out.push_back(cm(xy[2 * points - 2]));
    out.push_back(cm(xy[2 * points - 1]));
  }
  return out;
}

}  // namespace

void LiveMap::add_scan(const odometry::Points& points, const odometry::Pose& pose) {
  const odometry::Vec3 origin = pose.translation();
  const odometry::Mat3 rotation = pose.rotation();
  std::vector<odometry::Vec3> world;
  world.reserve(points.size() / size_t(options_.point_stride) + 1);
  std::vector<double> floor_candidates;
  for (size_t i = 0; i < points.size(); i += size_t(options_.point_stride)) {
    const odometry::Vec3 p = rotation * points[i] + origin;
    world.push_back(p);
    if ((p - origin).head<2>().norm() < options_.floor_radius_m && p.z() < origin.z() - options_.floor_below_m)
      floor_candidates.push_back(p.z());
  }
  const size_t scan_stride = std::max<size_t>(1, (world.size() + options_.max_scan_points - 1) / options_.max_scan_points);

  std::lock_guard<std::mutex> lock(mutex_);
  // The floor under the sensor follows stairs: the 10th percentile of the low points near it, when there are some.
  if (floor_candidates.size() >= 30) {
    auto nth = floor_candidates.begin() + long(floor_candidates.size() / 10);
    std::nth_element(floor_candidates.begin(), nth, floor_candidates.end());
    floor_z_ = *nth;
    has_floor_ = true;
  }
  if (has_floor_) {
    for (const auto& p : world) {
      const double above = p.z() - floor_z_;
      if (above < options_.band_low_m || above > options_.band_high_m) continue;
      const auto ix = int32_t(std::floor(p.x() / options_.cell_m)), iy = int32_t(std::floor(p.y() / options_.cell_m));
      if (++hits_[pack(ix, iy)] == options_.hits_to_occupy) {
        cells_.push_back(ix);
        cells_.push_back(iy);
      }
    }
  }
  scan_.clear();
  for (size_t i = 0; i < world.size(); i += scan_stride) {
    scan_.push_back(float(world[i].x()));
    scan_.push_back(float(world[i].y()));
  }
  x_ = origin.x();
  y_ = origin.y();
  // Yaw of the sensor's forward (x) axis in the world's xy plane.
  const odometry::Vec3 forward = rotation.col(0);
  yaw_ = std::atan2(forward.y(), forward.x());
  has_pose_ = true;
  trajectory_.push_back(float(x_));
  trajectory_.push_back(float(y_));
}

void LiveMap::reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  base_version_ += int64_t(cells_.size() / 2) + 1;
  hits_.clear();
  cells_.clear();
  trajectory_.clear();
  scan_.clear();
  has_pose_ = has_floor_ = false;
}

int64_t LiveMap::version() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return base_version_ + int64_t(cells_.size() / 2);
}

nlohmann::json LiveMap::json(int64_t since) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const int64_t version = base_version_ + int64_t(cells_.size() / 2);
  const bool reset = since < base_version_ || since > version;
  const size_t first = reset ? 0 : size_t(since - base_version_) * 2;
  nlohmann::json cells(std::vector<int32_t>(cells_.begin() + long(first), cells_.end()));
  nlohmann::json pose = nlohmann::json::array();
  if (has_pose_) pose = {cm(x_), cm(y_), std::round(yaw_ * 1000.0) / 1000.0};
  return {{"version", version},
          {"cell_m", options_.cell_m},
          {"cells", std::move(cells)},
          {"trajectory", xy_list(trajectory_, options_.max_trajectory_points)},
          {"scan", xy_list(scan_, options_.max_scan_points)},
          {"pose", std::move(pose)},
          {"reset", reset && since != 0}};
}

}  // namespace hisc::capture
