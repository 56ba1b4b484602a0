#pragma once
// Point-to-plane Gauss-Newton registration of a deskewed scan against the voxel map, with a Geman-McClure
// weight, a prior on the predicted pose (so that directions the scene leaves unconstrained, like a corridor's
// length, follow the IMU and motion prediction) and a weak pull of the up axis towards the IMU's gravity.
#include <optional>

#include "odometry/types.hpp"
#include "odometry/voxel_map.hpp"

namespace hisc::odometry {

struct RegistrationOptions {
  int max_iterations = 12;
  double convergence = 1e-4;            // |increment| (rad and m) that ends the iterations
  double point_sigma_m = 0.05;          // plane distance noise
  double prior_rotation_sigma = 0.02;   // rad: the gyro's prediction over one scan
  double prior_translation_sigma = 0.1;  // m: the motion model's prediction over one scan
  double gravity_sigma = 0.05;          // of the up axis (unit vector); weak: the map holds the tilt
  // A translation direction whose information from the points is below this fraction of the best constrained
  // one is degenerate (a corridor's length): the points' pull along it is dropped and the prior holds it.
  double degenerate_ratio = 0.02;
};

struct RegistrationResult {
  Pose pose = Pose::Identity();
  int correspondences = 0;
  double fitness = 0.0;  // mean absolute plane distance of the inliers, m
  int iterations = 0;
  bool degenerate = false;
  double constraint_ratio = 0.0;  // smallest / largest eigenvalue of the points' translation information
};

// `points`: deskewed, in the sensor frame at the scan end. `up_in_sensor`: the IMU's up direction, if known.
RegistrationResult register_scan(const Points& points, const VoxelMap& map, const Pose& prediction,
                                 double max_distance_m, const std::optional<Vec3>& up_in_sensor,
                                 const RegistrationOptions& options);

}  // namespace hisc::odometry
