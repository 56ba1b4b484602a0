#include "odometry/downsample.hpp"

#include <unordered_map>

#include "odometry/voxel_map.hpp"

namespace hisc::odometry {

namespace {

struct Cell {
  Vec3 sum = Vec3::Zero();
  int count = 0;
  size_t nearest = 0;
  double nearest_d2 = 0.0;
};

}  // namespace

std::vector<size_t> voxel_downsample(const Points& points, double voxel_size_m) {
  const double inverse = 1.0 / voxel_size_m;
  std::unordered_map<VoxelKey, size_t, VoxelKeyHash> index;
  index.reserve(points.size() / 4);
  std::vector<Cell> cells;
  std::vector<size_t> cell_of(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const VoxelKey k = (points[i] * inverse).array().floor().cast<int>();
    const auto [it, fresh] = index.try_emplace(k, cells.size());
    if (fresh) cells.emplace_back();
    cells[it->second].sum += points[i];
    ++cells[it->second].count;
    cell_of[i] = it->second;
  }
  for (size_t i = 0; i < points.size(); ++i) {
    Cell& c = cells[cell_of[i]];
    const double d2 = (points[i] - c.sum / c.count).squaredNorm();
    if (c.count > 0 && (c.nearest_d2 == 0.0 || d2 < c.nearest_d2)) {
      c.nearest = i;
      c.nearest_d2 = d2 > 0.0 ? d2 : 1e-300;
    }
  }
  std::vector<size_t> kept;
  kept.reserve(cells.size());
  for (const Cell& c : cells) kept.push_back(c.nearest);
  return kept;
}

}  // namespace hisc::odometry
