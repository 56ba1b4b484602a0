#include "odometry/voxel_map.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

namespace hisc::odometry {

namespace {

constexpr int kMaxNeighbours = 8;

}  // namespace

void VoxelMap::insert(const Points& world_points, int64_t scan_index) {
  if (first_scan_ < 0) first_scan_ = scan_index;
  const float spacing2 = float(options_.min_point_spacing_m * options_.min_point_spacing_m);
  for (const Vec3& p : world_points) {
    auto [it, fresh] = voxels_.try_emplace(key(p));
    Voxel& v = it->second;
    if (fresh) {
      v.first_seen = scan_index;
      v.points.reserve(size_t(options_.max_points_per_voxel));
    }
    v.last_seen = scan_index;
    if (int(v.points.size()) >= options_.max_points_per_voxel) continue;
    const Eigen::Vector3f q = p.cast<float>();
    const bool crowded = std::any_of(v.points.begin(), v.points.end(),
                                     [&](const Eigen::Vector3f& m) { return (m - q).squaredNorm() < spacing2; });
    if (!crowded) v.points.push_back(q);
  }
}

void VoxelMap::prune(const Vec3& origin) {
  const double max2 = options_.max_distance_m * options_.max_distance_m;
  const Vec3 half = Vec3::Constant(0.5 * options_.voxel_size_m);
  for (auto it = voxels_.begin(); it != voxels_.end();) {
    const Vec3 centre = it->first.cast<double>() * options_.voxel_size_m + half;
    if ((centre - origin).squaredNorm() > max2)
      it = voxels_.erase(it);
    else
      ++it;
  }
  if (voxels_.size() <= options_.max_voxels) return;
  std::vector<int64_t> ages;
  ages.reserve(voxels_.size());
  for (const auto& kv : voxels_) ages.push_back(kv.second.last_seen);
  const size_t excess = voxels_.size() - options_.max_voxels;
  std::nth_element(ages.begin(), ages.begin() + excess, ages.end());
  const int64_t cutoff = ages[excess];
  for (auto it = voxels_.begin(); it != voxels_.end();) {
    if (it->second.last_seen < cutoff)
      it = voxels_.erase(it);
    else
      ++it;
  }
}

std::optional<Plane> VoxelMap::plane_near(const Vec3& p, double max_distance) const {
  const int k = std::clamp(options_.plane_neighbours, 3, kMaxNeighbours);
  // The 2 x 2 x 2 voxels whose shared corner is nearest to p hold every map point within half a voxel of it.
  const Vec3 scaled = p / options_.voxel_size_m;
  const VoxelKey low = (scaled.array() - 0.5).floor().cast<int>();
  const Eigen::Vector3f q = p.cast<float>();
  std::array<float, kMaxNeighbours> best_d2;
  std::array<const Eigen::Vector3f*, kMaxNeighbours> best{};
  std::array<bool, kMaxNeighbours> best_young{};
  best_d2.fill(float(options_.max_neighbour_distance_m * options_.max_neighbour_distance_m));
  int found = 0;
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz) {
        const auto it = voxels_.find(low + VoxelKey(dx, dy, dz));
        if (it == voxels_.end()) continue;
        const bool young = !usable(it->second);
        for (const Eigen::Vector3f& m : it->second.points) {
          const float d2 = (m - q).squaredNorm();
          if (d2 >= best_d2[size_t(k - 1)]) continue;
          int i = std::min(found, k - 1);  // insertion into the sorted k nearest
          while (i > 0 && best_d2[size_t(i - 1)] > d2) {
            best_d2[size_t(i)] = best_d2[size_t(i - 1)];
            best[size_t(i)] = best[size_t(i - 1)];
            best_young[size_t(i)] = best_young[size_t(i - 1)];
            --i;
          }
          best_d2[size_t(i)] = d2;
          best[size_t(i)] = &m;
          best_young[size_t(i)] = young;
          found = std::min(found + 1, k);
        }
      }
  if (found < k) return std::nullopt;
  // A young surface among the nearest hides the point: matched past it to an older surface, the point would pull
  // the scan towards where the map is mature (a pillar's new side face onto its known front face).
  if (std::any_of(best_young.begin(), best_young.begin() + k, [](bool y) { return y; })) return std::nullopt;
  Vec3 mean = Vec3::Zero();
  for (int i = 0; i < k; ++i) mean += best[size_t(i)]->cast<double>();
  mean /= k;
  Mat3 cov = Mat3::Zero();
  for (int i = 0; i < k; ++i) {
    const Vec3 d = best[size_t(i)]->cast<double>() - mean;
    cov += d * d.transpose();
  }
  cov /= k;
  Eigen::SelfAdjointEigenSolver<Mat3> eig;
  eig.computeDirect(cov);
  const Vec3 ev = eig.eigenvalues().cwiseMax(0.0);  // ascending
  const double thickness = options_.max_plane_thickness_m, extent = options_.min_plane_extent_m;
  if (ev(0) > thickness * thickness || ev(1) < extent * extent) return std::nullopt;
  Plane plane;
  plane.centroid = mean;
  plane.normal = eig.eigenvectors().col(0).normalized();
  if (std::abs(plane.normal.dot(p - mean)) >= max_distance) return std::nullopt;
  return plane;
}

}  // namespace hisc::odometry
