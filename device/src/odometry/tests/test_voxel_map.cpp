// The local map stays bounded: by distance from the sensor and by its voxel budget.
#include <gtest/gtest.h>

#include "odometry/voxel_map.hpp"

using namespace hisc::odometry;

namespace {

// A floor strip 4 m wide and 1 m long at x, one point every 5 cm.
Points floor_patch(double x) {
  Points p;
  for (double dx = 0; dx < 1.0; dx += 0.05)
    for (double y = -2.0; y < 2.0; y += 0.05) p.emplace_back(x + dx, y, 0.0);
  return p;
}

}  // namespace

TEST(VoxelMap, PruningBoundsTheMapOnALongWalk) {
  VoxelMapOptions o;
  o.max_distance_m = 20.0;
  o.maturity_scans = 0;
  VoxelMap map(o);
  size_t largest = 0;
  for (int step = 0; step < 2000; ++step) {  // 2 km
    map.insert(floor_patch(step), step);
    map.prune(Vec3(step, 0, 1.7));
    largest = std::max(largest, map.size());
  }
  // 20 m behind (and nothing ahead yet) of a 4 m strip in 0.5 m voxels: 16 voxels a metre, plus the boundary.
  EXPECT_LE(largest, size_t(21 * 16));
  EXPECT_GE(largest, size_t(19 * 16));
  EXPECT_EQ(map.plane_near(Vec3(10, 0, 0.01), 0.5), std::nullopt);  // the start is gone
  const std::optional<Plane> here = map.plane_near(Vec3(1995.2, 0.3, 0.02), 0.5);
  ASSERT_NE(here, std::nullopt);
  EXPECT_NEAR(std::abs(here->normal.z()), 1.0, 1e-6);
}

TEST(VoxelMap, VoxelBudgetDropsTheOldestVoxels) {
  VoxelMapOptions o;
  o.max_distance_m = 1e6;
  o.max_voxels = 100;
  o.maturity_scans = 0;
  VoxelMap map(o);
  for (int step = 0; step < 50; ++step) {
    map.insert(floor_patch(step), step);
    map.prune(Vec3(step, 0, 0));
    EXPECT_LE(map.size(), 100u + 16u);  // the budget, give or take the newest patch (16 voxels)
  }
  EXPECT_NE(map.plane_near(Vec3(49.5, 0.1, 0.0), 0.5), std::nullopt);
  EXPECT_EQ(map.plane_near(Vec3(0.5, 0.1, 0.0), 0.5), std::nullopt);
}

TEST(VoxelMap, VoxelsSeenBrieflyAreNotMatched) {
  VoxelMapOptions o;
  o.maturity_scans = 20;
  VoxelMap map(o);
  map.insert(floor_patch(0.0), 0);  // the first scan counts at once
  for (int scan = 1; scan <= 30; ++scan) {
    map.insert(floor_patch(0.0), scan);       // static structure, seen again and again
    map.insert(floor_patch(scan * 0.1 + 5.0), scan);  // a trail: each voxel in view for a few scans
  }
  EXPECT_NE(map.plane_near(Vec3(0.3, 0.3, 0.01), 0.2), std::nullopt);
  EXPECT_EQ(map.plane_near(Vec3(7.2, 0.3, 0.01), 0.2), std::nullopt);
  map.insert(floor_patch(0.0), 31);
  for (int scan = 31; scan <= 60; ++scan) map.insert(floor_patch(7.0), scan);
  EXPECT_NE(map.plane_near(Vec3(7.2, 0.3, 0.01), 0.2), std::nullopt);  // the same place in view for long enough
}

TEST(VoxelMap, APointMatchesThePlaneOfTheNeighbouringVoxel) {
  VoxelMap map;
  map.insert(floor_patch(0.0), 0);
  // 3 cm below the floor, in the empty voxel under the floor's (z in [-0.5, 0)):
  const Vec3 below(0.3, 0.3, -0.03);
  const std::optional<Plane> p = map.plane_near(below, 0.2);
  ASSERT_NE(p, std::nullopt);
  EXPECT_NEAR(std::abs(p->normal.dot(below - p->centroid)), 0.03, 1e-9);
  EXPECT_EQ(map.plane_near(Vec3(0.3, 0.3, 0.4), 0.2), std::nullopt);  // farther than the correspondence distance
}
