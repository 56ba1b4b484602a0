#pragma once
// A decoded Ouster frame into a Scan: a strided subset of the pixels with a return, each with its column's time,
// without the points on the wearer (a fixed mask in the sensor frame: a sphere around the sensor and a cylinder
// down the body; the LiDAR rides on the head).
#include "odometry/types.hpp"
#include "ouster/frame_assembler.hpp"
#include "ouster/xyz_lut.hpp"

namespace hisc::odometry {

struct SelfMask {
  double near_radius_m = 0.6;  // nothing nearer the sensor is the scene
  // The body below the sensor: a cylinder along `down` (sensor frame, unit), from the sensor down `length_m`.
  // Default: the rig's mount, spin axis tilted 45 degrees forward (common/config/rig.json).
  Vec3 down = Vec3(std::sqrt(0.5), 0.0, -std::sqrt(0.5));
  double radius_m = 0.45;
  double length_m = 2.0;
  bool enabled = true;

  bool masked(const Vec3& p) const;
};

// The down direction in the sensor frame of a head mount whose spin axis is tilted `tilt_down_deg` forward.
Vec3 mount_down_direction(double tilt_down_deg);

struct ScanOptions {
  int row_stride = 2;  // every second beam and column: ~33k candidate pixels of 128 x 1024
  int column_stride = 2;
  double max_range_m = 100.0;
  SelfMask mask;
};

class ScanBuilder {
 public:
  ScanBuilder(const ouster::SensorInfo& info, ScanOptions options = {});
  // `frame` may be partial: missing columns (timestamp 0) give no points.
  Scan build(const ouster::LidarFrame& frame) const;
  const ScanOptions& options() const { return options_; }

 private:
  ouster::XyzLut lut_;
  int fps_;
  ScanOptions options_;
};

}  // namespace hisc::odometry
