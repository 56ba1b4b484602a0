#pragma once
// The local map: a hash of voxels, each holding the running mean and covariance of the points that fell into it
// (up to a cap) and the plane they fit. Registration matches a point to the best plane of its voxel and the
// three neighbours nearest to it. Pruned by distance from the sensor and by a voxel budget, so it stays bounded.
#include <unordered_map>

#include "odometry/types.hpp"

namespace hisc::odometry {

using VoxelKey = Eigen::Vector3i;

struct VoxelKeyHash {
  size_t operator()(const VoxelKey& k) const {
    return size_t(uint32_t(k.x()) * 73856093u ^ uint32_t(k.y()) * 19349669u ^ uint32_t(k.z()) * 83492791u);
  }
};

struct Plane {
  Vec3 centroid = Vec3::Zero();
  Vec3 normal = Vec3::UnitZ();
};

struct Voxel {
  Vec3 anchor = Vec3::Zero();  // first point: sums are kept relative to it for precision far from the origin
  Vec3 sum = Vec3::Zero();
  Mat3 sum_outer = Mat3::Zero();
  int count = 0;
  int64_t first_seen = 0;  // scan index of the first insertion
  int64_t last_seen = 0;   // scan index of the last insertion
  bool planar = false;
  Plane plane;
};

struct VoxelMapOptions {
  double voxel_size_m = 0.5;
  int max_points_per_voxel = 40;
  double max_distance_m = 50.0;  // voxels farther than this from the sensor are dropped
  size_t max_voxels = 200'000;   // past this the voxels seen longest ago are dropped
  int min_points_for_plane = 6;
  double max_plane_thickness = 0.12;  // sqrt(smallest / middle eigenvalue) of a plane
  // A voxel is matched only once it has been seen over this many scans (voxels of the first scan count at
  // once): against a person walking beside the wearer, who leaves a trail of voxels each seen briefly. Off:
  // at 20 scans the gym sequence lost too many planes (ATE 17.6 % against 8.5 %, docs/odometry.md).
  int maturity_scans = 0;
};

class VoxelMap {
 public:
  explicit VoxelMap(VoxelMapOptions options = {}) : options_(options) {}

  void insert(const Points& world_points, int64_t scan_index);
  // Drops voxels beyond max_distance_m of `origin`, then the oldest ones past max_voxels.
  void prune(const Vec3& origin);
  // The plane nearest to `p` among its voxel and the three face neighbours on its side; nullptr when none.
  const Plane* plane_near(const Vec3& p, double max_distance) const;

  size_t size() const { return voxels_.size(); }
  bool empty() const { return voxels_.empty(); }
  const VoxelMapOptions& options() const { return options_; }
  VoxelKey key(const Vec3& p) const {
    return (p / options_.voxel_size_m).array().floor().cast<int>();
  }

 private:
  void refit(Voxel& v) const;
  bool usable(const Voxel& v) const {
    return v.planar && (v.last_seen - v.first_seen >= options_.maturity_scans || v.first_seen == first_scan_);
  }

  VoxelMapOptions options_;
  std::unordered_map<VoxelKey, Voxel, VoxelKeyHash> voxels_;
  int64_t first_scan_ = -1;
};

}  // namespace hisc::odometry
