#pragma once
// Voxel-grid downsampling: the first point of each occupied voxel, in input order.
#include "odometry/types.hpp"

namespace hisc::odometry {

std::vector<size_t> voxel_downsample(const Points& points, double voxel_size_m);

}  // namespace hisc::odometry
