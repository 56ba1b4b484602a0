#pragma once
// Ranges to points: a direction and an offset per pixel, in the exact operation order of ouster-sdk.
#include <cstdint>
#include <vector>

#include "ouster/metadata.hpp"

namespace hisc::ouster {

struct XyzLut {
  int width = 0, height = 0;
  std::vector<double> direction;  // H*W*3, row-major pixels, unit vectors scaled to m per mm
  std::vector<double> offset;     // H*W*3, m
};

// Sensor frame without extrinsics: beam_to_lidar, then lidar_to_sensor.
XyzLut make_xyz_lut(const SensorInfo& info);

// H*W*3 doubles: range * direction + offset, exactly 0 where the range is 0.
std::vector<double> range_to_xyz(const XyzLut& lut, const std::vector<uint32_t>& range);
// The same into a caller's buffer of range.size() * 3 doubles (no allocation per frame).
void range_to_xyz(const XyzLut& lut, const std::vector<uint32_t>& range, double* xyz);

}  // namespace hisc::ouster
