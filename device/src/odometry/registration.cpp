#include "odometry/registration.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

namespace hisc::odometry {

namespace {

// The increment is applied on the left, in the world frame: T <- [exp(dtheta), dt] T.
Pose apply(const Vec6& delta, const Pose& t) {
  Pose step = Pose::Identity();
  step.linear() = so3_exp(delta.head<3>());
  step.translation() = delta.tail<3>();
  return step * t;
}

// The prior's residual: where T is relative to the prediction, in the same left-increment coordinates.
Vec6 prior_error(const Pose& t, const Pose& prediction) {
  Vec6 e;
  const Mat3 dr = t.linear() * prediction.linear().transpose();
  e.head<3>() = so3_log(dr);
  e.tail<3>() = t.translation() - dr * prediction.translation();
  return e;
}

}  // namespace

RegistrationResult register_scan(const Points& points, const VoxelMap& map, const Pose& prediction,
                                 double max_distance_m, const std::optional<Vec3>& up_in_sensor,
                                 const RegistrationOptions& o) {
  RegistrationResult result;
  result.pose = prediction;
  const double kappa = max_distance_m / 3.0;  // Geman-McClure scale
  const double kappa2 = kappa * kappa;
  const double point_info = 1.0 / (o.point_sigma_m * o.point_sigma_m);
  Vec6 prior_info;
  prior_info << Vec3::Constant(1.0 / (o.prior_rotation_sigma * o.prior_rotation_sigma)),
      Vec3::Constant(1.0 / (o.prior_translation_sigma * o.prior_translation_sigma));
  const double gravity_info = 1.0 / (o.gravity_sigma * o.gravity_sigma);
  Mat6 points_h = Mat6::Zero();
  for (int iteration = 0; iteration < o.max_iterations; ++iteration) {
    Mat6 h = Mat6::Zero();
    Vec6 g = Vec6::Zero();
    int used = 0;
    double residual_sum = 0.0;
    const Mat3 r = result.pose.linear();
    const Vec3 t = result.pose.translation();
    for (const Vec3& p : points) {
      const Vec3 q = r * p + t;
      const Plane* plane = map.plane_near(q, max_distance_m);
      if (!plane) continue;
      const double e = plane->normal.dot(q - plane->centroid);
      const double s = kappa2 + e * e;
      const double w = point_info * kappa2 * kappa2 / (s * s);
      Vec6 j;
      j.head<3>() = q.cross(plane->normal);
      j.tail<3>() = plane->normal;
      h.selfadjointView<Eigen::Upper>().rankUpdate(j, w);
      g += w * e * j;
      ++used;
      residual_sum += std::abs(e);
    }
    points_h = h.selfadjointView<Eigen::Upper>();
    h = points_h;
    // Degenerate translation directions: the points' information and gradient along them are projected out.
    const Eigen::SelfAdjointEigenSolver<Mat3> translation(points_h.bottomRightCorner<3, 3>());
    const Vec3 ev = translation.eigenvalues();
    result.constraint_ratio = ev(2) > 0.0 ? std::max(0.0, ev(0)) / ev(2) : 0.0;
    result.degenerate = result.constraint_ratio < o.degenerate_ratio;
    if (result.degenerate) {
      Mat3 keep = Mat3::Identity();
      for (int k = 0; k < 3; ++k)
        if (ev(k) < o.degenerate_ratio * ev(2)) keep -= translation.eigenvectors().col(k) * translation.eigenvectors().col(k).transpose();
      Mat6 project = Mat6::Identity();
      project.bottomRightCorner<3, 3>() = keep;
      h = project * h * project;
      g = project * g;
    }
    result.correspondences = used;
    result.fitness = used ? residual_sum / used : 0.0;
    // Prior on the prediction (Jacobian ~ identity in the left-increment coordinates).
    const Vec6 pe = prior_error(result.pose, prediction);
    h.diagonal() += prior_info;
    g += prior_info.cwiseProduct(pe);
    if (up_in_sensor) {
      // Residual R u - z: the sensor's up axis (as the IMU sees it) mapped to the world should be +Z.
      const Vec3 u = r * *up_in_sensor;
      const Vec3 e = u - Vec3::UnitZ();
      const Mat3 j = -skew(u);  // d(exp(dtheta) u)/d dtheta
      h.topLeftCorner<3, 3>() += gravity_info * j.transpose() * j;
      g.head<3>() += gravity_info * j.transpose() * e;
    }
    const Vec6 delta = -h.ldlt().solve(g);
    result.pose = apply(delta, result.pose);
    result.iterations = iteration + 1;
    if (delta.norm() < o.convergence) break;
  }
  return result;
}

}  // namespace hisc::odometry
