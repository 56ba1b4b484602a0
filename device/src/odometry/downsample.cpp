#include "odometry/downsample.hpp"

#include <unordered_set>

#include "odometry/voxel_map.hpp"

namespace hisc::odometry {

std::vector<size_t> voxel_downsample(const Points& points, double voxel_size_m) {
  std::unordered_set<VoxelKey, VoxelKeyHash> seen;
  seen.reserve(points.size() / 4);
  std::vector<size_t> kept;
  const double inverse = 1.0 / voxel_size_m;
  for (size_t i = 0; i < points.size(); ++i) {
    const VoxelKey k = (points[i] * inverse).array().floor().cast<int>();
    if (seen.insert(k).second) kept.push_back(i);
  }
  return kept;
}

}  // namespace hisc::odometry
