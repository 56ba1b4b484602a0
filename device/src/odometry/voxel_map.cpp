#include "odometry/voxel_map.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace hisc::odometry {

void VoxelMap::refit(Voxel& v) const {
  v.planar = false;
  if (v.count < options_.min_points_for_plane) return;
  const Vec3 mean = v.sum / v.count;
  const Mat3 cov = v.sum_outer / v.count - mean * mean.transpose();
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(cov);
  const Vec3 ev = eig.eigenvalues().cwiseMax(0.0);  // ascending
  if (ev(1) <= 0.0 || ev(0) > options_.max_plane_thickness * options_.max_plane_thickness * ev(1)) return;
  v.plane.centroid = v.anchor + mean;
  v.plane.normal = eig.eigenvectors().col(0);
  v.planar = true;
}

void VoxelMap::insert(const Points& world_points, int64_t scan_index) {
  if (first_scan_ < 0) first_scan_ = scan_index;
  std::vector<Voxel*> touched;
  for (const Vec3& p : world_points) {
    auto [it, fresh] = voxels_.try_emplace(key(p));
    Voxel& v = it->second;
    if (fresh) {
      v.anchor = p;
      v.first_seen = scan_index;
    }
    v.last_seen = scan_index;
    if (v.count >= options_.max_points_per_voxel) continue;
    const Vec3 d = p - v.anchor;
    v.sum += d;
    v.sum_outer += d * d.transpose();
    if (touched.empty() || touched.back() != &v) touched.push_back(&v);
    ++v.count;
  }
  for (Voxel* v : touched) refit(*v);
}

void VoxelMap::prune(const Vec3& origin) {
  const double max2 = options_.max_distance_m * options_.max_distance_m;
  for (auto it = voxels_.begin(); it != voxels_.end();) {
    if ((it->second.anchor - origin).squaredNorm() > max2)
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

const Plane* VoxelMap::plane_near(const Vec3& p, double max_distance) const {
  const Vec3 scaled = p / options_.voxel_size_m;
  const Eigen::Vector3d floor = scaled.array().floor();
  const VoxelKey k = floor.cast<int>();
  const Vec3 frac = scaled - floor;
  const double reach2 = options_.voxel_size_m * options_.voxel_size_m;
  const Plane* best = nullptr;
  double best_distance = max_distance;
  auto consider = [&](const VoxelKey& key) {
    const auto it = voxels_.find(key);
    if (it == voxels_.end() || !usable(it->second)) return;
    const Plane& plane = it->second.plane;
    const Vec3 d = p - plane.centroid;
    if (d.squaredNorm() > reach2) return;
    const double distance = std::abs(plane.normal.dot(d));
    if (distance < best_distance) {
      best_distance = distance;
      best = &plane;
    }
  };
  consider(k);
  for (int axis = 0; axis < 3; ++axis) {
    VoxelKey n = k;
    n(axis) += frac(axis) < 0.5 ? -1 : 1;
    consider(n);
  }
  return best;
}

}  // namespace hisc::odometry
