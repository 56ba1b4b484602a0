#pragma once
// Voxel-grid downsampling: of each occupied voxel the point nearest the voxel's centroid, in the voxels' order of
// first appearance. Not the first point: which point comes first depends on its noise (see the tests).
#include "odometry/types.hpp"

namespace hisc::odometry {

std::vector<size_t> voxel_downsample(const Points& points, double voxel_size_m);

}  // namespace hisc::odometry
