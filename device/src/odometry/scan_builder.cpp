#include "odometry/scan_builder.hpp"

#include <cmath>

namespace hisc::odometry {

bool SelfMask::masked(const Vec3& p) const {
  if (p.squaredNorm() < near_radius_m * near_radius_m) return true;
  if (!enabled) return false;
  const double along = p.dot(down);
  if (along <= 0.0 || along > length_m) return false;
  return (p - along * down).squaredNorm() < radius_m * radius_m;
}

Vec3 mount_down_direction(double tilt_down_deg) {
  // Sensor +X points forward pitched down by the tilt, +Z is the spin axis leaning forward (docs/simulation.md).
  const double t = tilt_down_deg * M_PI / 180.0;
  return Vec3(std::sin(t), 0.0, -std::cos(t));
}

ScanBuilder::ScanBuilder(const ouster::SensorInfo& info, ScanOptions options)
    : lut_(ouster::make_xyz_lut(info)), fps_(info.fps), options_(options) {}

Scan ScanBuilder::build(const ouster::LidarFrame& frame) const {
  Scan scan;
  scan.frame_id = frame.frame_id;
  const int w = frame.width, h = frame.height;
  int first = -1, last = -1;
  for (int c = 0; c < w; ++c) {
    if (frame.timestamp[c] == 0) continue;
    if (first < 0) first = c;
    last = c;
  }
  if (first < 0) return scan;  // no column arrived: no points, no time
  double column_ns = fps_ > 0 ? 1e9 / (double(w) * fps_) : 0.0;
  if (column_ns == 0.0 && last > first)
    column_ns = double(frame.timestamp[last] - frame.timestamp[first]) / double(last - first);
  scan.end_time_ns = int64_t(frame.timestamp[last]) + int64_t(std::llround(column_ns * (w - 1 - last)));
  const double max2 = options_.max_range_m * options_.max_range_m;
  scan.points.reserve(size_t(w / options_.column_stride) * size_t(h / options_.row_stride) / 2);
  for (int c = 0; c < w; c += options_.column_stride) {
    if (frame.timestamp[c] == 0) continue;
    const float dt = float(double(int64_t(frame.timestamp[c]) - scan.end_time_ns) * 1e-9);
    for (int r = 0; r < h; r += options_.row_stride) {
      const size_t i = size_t(r) * w + c;
      const uint32_t range = frame.range[i];
      if (range == 0) continue;
      const double* d = &lut_.direction[3 * i];
      const double* o = &lut_.offset[3 * i];
      const Vec3 p(range * d[0] + o[0], range * d[1] + o[1], range * d[2] + o[2]);
      if (p.squaredNorm() > max2 || options_.mask.masked(p)) continue;
      scan.points.push_back(p);
      scan.time_s.push_back(dt);
    }
  }
  return scan;
}

}  // namespace hisc::odometry
