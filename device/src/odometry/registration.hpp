#pragma once
// Point-to-plane registration of a deskewed scan against the voxel map: the iterated update of the IMU filter
// (Gauss-Newton with a Geman-McClure weight on the points plus the filter's prior on the predicted pose, so that
// directions the scene leaves unconstrained, like a corridor's length, follow the IMU) and a weak pull of the up
// axis towards the IMU's gravity. Error coordinates: rotation on the left in the world, then position.
#include <optional>

#include "odometry/types.hpp"
#include "odometry/voxel_map.hpp"

namespace hisc::odometry {

struct RegistrationOptions {
  int max_iterations = 12;
  double convergence = 1e-4;            // |increment| (rad and m) that ends the iterations
  double point_sigma_m = 0.05;          // plane distance noise
  double research_distance_m = 0.05;    // a point moved farther than this by an iteration has its plane searched again
  double gravity_sigma = 0.05;          // of the up axis (unit vector); weak: the map holds the tilt
  // A translation direction whose information from the points is below this fraction of the best constrained
  // one is degenerate (a corridor's length): reported, and the IMU's prior is what holds it.
  double degenerate_ratio = 0.02;
  bool drop_degenerate = true;  // drop the points' information along them (else keep it, weak as it is)
};

struct RegistrationResult {
  Pose pose = Pose::Identity();
  int correspondences = 0;
  double fitness = 0.0;  // mean absolute plane distance of the inliers, m
  int iterations = 0;
  bool degenerate = false;
  double constraint_ratio = 0.0;  // smallest / largest eigenvalue of the points' translation information
  Mat6 information = Mat6::Zero();  // of the points and the gravity term at the result (the filter's update)
};

// `points`: deskewed, in the sensor frame at the scan end. `prior_information`: of the prediction, in the error
// coordinates. `up_in_sensor`: the IMU's up direction, if known.
RegistrationResult register_scan(const Points& points, const VoxelMap& map, const Pose& prediction,
                                 const Mat6& prior_information, double max_distance_m,
                                 const std::optional<Vec3>& up_in_sensor, const RegistrationOptions& options);

}  // namespace hisc::odometry
