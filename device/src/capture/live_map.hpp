#pragma once
// The phone page's top view (issue 9): occupied 0.25 m cells of the registered scans in the odometry's world xy
// (points in a height band above the floor under the sensor, so walls show and the floor does not), the whole
// trajectory and the current scan. Written by the odometry thread, read by the HTTP threads.
#include <cstdint>
#include <mutex>
#include <nlohmann/json.hpp>
#include <unordered_map>
#include <vector>

#include "odometry/types.hpp"

namespace hisc::capture {

struct LiveMapOptions {
  double cell_m = 0.25;
  double band_low_m = 0.3, band_high_m = 2.0;  // above the floor level
  int hits_to_occupy = 3;          // points a cell needs (a stray return or a passer-by's trail stays out)
  int point_stride = 4;            // of the scan's points, for the cells
  double floor_radius_m = 4.0;     // the floor level: a low percentile of the points this near the sensor ...
  double floor_below_m = 0.8;      // ... and this far below it
  size_t max_trajectory_points = 2000, max_scan_points = 1500;
};

class LiveMap {
 public:
  explicit LiveMap(LiveMapOptions options = {}) : options_(options) {}

  // One registered scan: its points in the sensor frame and the pose world_T_sensor.
  void add_scan(const odometry::Points& points, const odometry::Pose& pose);
  // The odometry started again (new world frame): clients get `reset` and everything anew.
  void reset();

  // The contract's /api/map JSON: cells added after `since` (all of them when `since` is older than the last
  // reset), the decimated trajectory and scan, the pose [x, y, yaw].
  nlohmann::json json(int64_t since) const;
  int64_t version() const;

 private:
  LiveMapOptions options_;
  mutable std::mutex mutex_;
  std::unordered_map<int64_t, int> hits_;  // packed cell -> points
  std::vector<int32_t> cells_;             // occupied cells in the order they became so: ix, iy, ...
  int64_t base_version_ = 0;               // version at the last reset
  std::vector<float> trajectory_;          // x, y per pose
  std::vector<float> scan_;                // x, y, decimated
  double x_ = 0, y_ = 0, yaw_ = 0;
  bool has_pose_ = false;
  double floor_z_ = 0;
  bool has_floor_ = false;
};

}  // namespace hisc::capture
