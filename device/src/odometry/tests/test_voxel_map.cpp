// The local map stays bounded: by distance from the sensor and by its voxel budget.
#include <gtest/gtest.h>

#include <random>

#include "odometry/downsample.hpp"
#include "odometry/voxel_map.hpp"

using namespace hisc::odometry;

namespace {

// A floor strip 4 m wide and 1 m long at x, one point every 7 cm (wider than the map's point spacing).
Points floor_patch(double x) {
  Points p;
  for (double dx = 0; dx < 1.0; dx += 0.07)
    for (double y = -2.0; y < 2.0; y += 0.07) p.emplace_back(x + dx, y, 0.0);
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
  o.min_point_spacing_m = 0.08;  // the trail's shifted patches would fill its voxels denser than planes are fitted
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

TEST(VoxelMap, AYoungSurfaceHidesTheOlderOneBehindIt) {
  VoxelMapOptions o;
  o.maturity_scans = 20;
  o.max_neighbour_distance_m = 1.0;
  VoxelMap map(o);
  map.insert(floor_patch(0.0), 0);
  for (int scan = 1; scan <= 30; ++scan) map.insert(floor_patch(0.0), scan);
  // A table top 0.55 m above the floor, seen for two scans: a point on it must not be matched past it to the
  // floor below (which would pull the scan down), nor to the table's young points.
  Points top;
  for (double x = 0.2; x < 0.6; x += 0.05)
    for (double y = 0.2; y < 0.6; y += 0.05) top.emplace_back(x, y, 0.55);
  map.insert(top, 29);
  map.insert(top, 30);
  EXPECT_EQ(map.plane_near(Vec3(0.4, 0.4, 0.55), 1.0), std::nullopt);
  EXPECT_NE(map.plane_near(Vec3(0.9, -1.0, 0.01), 1.0), std::nullopt);  // the floor away from the table still is
}

TEST(VoxelDownsample, KeepsThePointNearestEachVoxelsCentroid) {
  const Points p{Vec3(0.01, 0.02, 0.02), Vec3(0.05, 0.05, 0.05), Vec3(0.09, 0.08, 0.08), Vec3(0.15, 0.05, 0.05)};
  EXPECT_EQ(voxel_downsample(p, 0.1), (std::vector<size_t>{1, 3}));
}

TEST(VoxelDownsample, KeptPointsOfANoisyPlaneSeenAtAGrazingAngleStayOnItOnAverage) {
  // Range noise along rays 20 degrees off the floor, points in sweep order: the first point of each voxel would
  // be one the noise carried in across its entry face, off the plane by the noise's normal part (a bias that
  // tilted the corridor's walls by a few millimetres a metre and turned the walk; docs/odometry.md).
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);
  const Vec3 ray(std::cos(0.35), 0.0, std::sin(0.35));
  Points p;
  for (double y = 0.0; y < 2.0; y += 0.05)
    for (double x = 0.0; x < 10.0; x += 0.005) p.push_back(Vec3(x, y, 0.0) + noise(rng) * ray);
  double mean_z = 0.0;
  const std::vector<size_t> kept = voxel_downsample(p, 0.2);
  for (size_t i : kept) mean_z += p[i].z() / double(kept.size());
  EXPECT_GT(kept.size(), 450u);
  EXPECT_LT(std::abs(mean_z), 6e-4);  // 3.4 mm of normal noise over ~500 points: 0.15 mm standard error
}
