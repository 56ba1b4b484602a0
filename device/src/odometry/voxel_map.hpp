#pragma once
// The local map: a hash of voxels holding the map's points (an iVox in the manner of Faster-LIO). Registration
// fits a plane to the k nearest map points around each query point, so that a surface smaller than a voxel (a
// pillar's face, a door frame) is still a plane even where its voxel also holds the surfaces beside it. Pruned by
// distance from the sensor and by a voxel budget, so it stays bounded.
#include <optional>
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
  std::vector<Eigen::Vector3f> points;  // world, at least min_point_spacing_m apart
  int64_t first_seen = 0;  // scan index of the first insertion
  int64_t last_seen = 0;   // scan index of the last insertion
};

struct VoxelMapOptions {
  double voxel_size_m = 0.5;
  int max_points_per_voxel = 60;
  double min_point_spacing_m = 0.05;  // a new point nearer than this to one of its voxel's is not stored
  double max_distance_m = 50.0;  // voxels farther than this from the sensor are dropped
  size_t max_voxels = 200'000;   // past this the voxels seen longest ago are dropped
  int plane_neighbours = 5;      // the k of the nearest-neighbour plane fit
  double max_neighbour_distance_m = 0.5;  // the k-th neighbour must be nearer than this
  double max_plane_thickness_m = 0.04;    // sqrt of the smallest eigenvalue of the neighbours' covariance
  // sqrt of the middle one: the neighbours must not lie on a line, and must spread enough for the normal to be
  // precise (the noise over this). Not relative to the largest: that let in 5 neighbours a few cm apart in densely
  // mapped patches, and the gym went from 0.06 to 0.24 % (docs/odometry.md).
  double min_plane_extent_m = 0.03;
  // A voxel is matched only once it has been seen over this many scans (voxels of the first scan count at
  // once): against a person walking beside the wearer, who leaves a trail of voxels each seen briefly (the
  // demo's 30 s gym: ATE 1.2 % off, 0.16 % at 20 scans; docs/odometry.md). With one plane per voxel it had cost
  // the gym too many planes; with the nearest-neighbour planes it does not.
  int maturity_scans = 20;
};

class VoxelMap {
 public:
  explicit VoxelMap(VoxelMapOptions options = {}) : options_(options) {}

  void insert(const Points& world_points, int64_t scan_index);
  // Drops voxels beyond max_distance_m of `origin`, then the oldest ones past max_voxels.
  void prune(const Vec3& origin);
  // The plane through the k map points nearest to `p` (searched in the 2 x 2 x 2 voxels around it), if they are
  // planar and it is within `max_distance` of it.
  std::optional<Plane> plane_near(const Vec3& p, double max_distance) const;

  size_t size() const { return voxels_.size(); }
  bool empty() const { return voxels_.empty(); }
  const VoxelMapOptions& options() const { return options_; }
  VoxelKey key(const Vec3& p) const {
    return (p / options_.voxel_size_m).array().floor().cast<int>();
  }

 private:
  bool usable(const Voxel& v) const {
    return v.last_seen - v.first_seen >= options_.maturity_scans || v.first_seen == first_scan_;
  }

  VoxelMapOptions options_;
  std::unordered_map<VoxelKey, Voxel, VoxelKeyHash> voxels_;
  int64_t first_scan_ = -1;
};

}  // namespace hisc::odometry
