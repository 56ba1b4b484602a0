#include "odometry/registration.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

namespace hisc::odometry {

namespace {

// The increment: rotation on the left in the world frame, position added: R <- exp(dtheta) R, p <- p + dp.
Pose apply(const Vec6& delta, const Pose& t) {
  Pose out = t;
  out.linear() = so3_exp(delta.head<3>()) * t.linear();
  out.translation() = t.translation() + delta.tail<3>();
  return out;
}

// Where T is relative to the prediction, in the same coordinates.
Vec6 prior_error(const Pose& t, const Pose& prediction) {
  Vec6 e;
  e.head<3>() = so3_log(t.linear() * prediction.linear().transpose());
  e.tail<3>() = t.translation() - prediction.translation();
  return e;
}

}  // namespace

RegistrationResult register_scan(const Points& points, const VoxelMap& map, const Pose& prediction,
                                 const Mat6& prior_information, double max_distance_m,
                                 const std::optional<Vec3>& up_in_sensor, const RegistrationOptions& o) {
  RegistrationResult result;
  result.pose = prediction;
  const double kappa = max_distance_m / 3.0;  // Geman-McClure scale
  const double kappa2 = kappa * kappa;
  const double point_info = 1.0 / (o.point_sigma_m * o.point_sigma_m);
  const double gravity_info = 1.0 / (o.gravity_sigma * o.gravity_sigma);
  const double research2 = o.research_distance_m * o.research_distance_m;
  std::vector<std::optional<Plane>> planes(points.size());
  Points searched_at(points.size());
  for (int iteration = 0; iteration < o.max_iterations; ++iteration) {
    Mat6 h = Mat6::Zero();
    Vec6 g = Vec6::Zero();
    int used = 0;
    double residual_sum = 0.0;
    const Mat3 r = result.pose.linear();
    const Vec3 t = result.pose.translation();
    for (size_t i = 0; i < points.size(); ++i) {
      const Vec3 rp = r * points[i];
      const Vec3 q = rp + t;
      // The neighbours' plane holds while the point stays near where it was searched.
      if (iteration == 0 || (q - searched_at[i]).squaredNorm() > research2) {
        planes[i] = map.plane_near(q, max_distance_m);
        searched_at[i] = q;
      }
      const std::optional<Plane>& plane = planes[i];
      if (!plane) continue;
      const double e = plane->normal.dot(q - plane->centroid);
      if (std::abs(e) >= max_distance_m) continue;
      const double s = kappa2 + e * e;
      const double w = point_info * kappa2 * kappa2 / (s * s);
      Vec6 j;
      j.head<3>() = rp.cross(plane->normal);
      j.tail<3>() = plane->normal;
      h.selfadjointView<Eigen::Upper>().rankUpdate(j, w);
      g += w * e * j;
      ++used;
      residual_sum += std::abs(e);
    }
    h = h.selfadjointView<Eigen::Upper>();
    const Eigen::SelfAdjointEigenSolver<Mat3> translation(h.bottomRightCorner<3, 3>());
    const Vec3 ev = translation.eigenvalues();
    result.constraint_ratio = ev(2) > 0.0 ? std::max(0.0, ev(0)) / ev(2) : 0.0;
    result.degenerate = result.constraint_ratio < o.degenerate_ratio;
    if (result.degenerate && o.drop_degenerate) {
      // The points' information along the weak directions is mostly their noise and the map's edges: the IMU's
      // prediction holds them.
      Mat3 keep = Mat3::Identity();
      for (int k = 0; k < 3; ++k)
        if (ev(k) < o.degenerate_ratio * ev(2))
          keep -= translation.eigenvectors().col(k) * translation.eigenvectors().col(k).transpose();
      Mat6 project = Mat6::Identity();
      project.bottomRightCorner<3, 3>() = keep;
      h = project * h * project;
      g = project * g;
    }
    result.correspondences = used;
    result.fitness = used ? residual_sum / used : 0.0;
    if (up_in_sensor) {
      // Residual R u - z: the sensor's up axis (as the IMU sees it) mapped to the world should be +Z.
      const Vec3 u = r * *up_in_sensor;
      const Vec3 e = u - Vec3::UnitZ();
      const Mat3 j = -skew(u);  // d(exp(dtheta) u)/d dtheta
      h.topLeftCorner<3, 3>() += gravity_info * j.transpose() * j;
      g.head<3>() += gravity_info * j.transpose() * e;
    }
    result.information = h;
    // The filter's prior on the prediction (Jacobian ~ identity in these coordinates).
    const Vec6 pe = prior_error(result.pose, prediction);
    const Vec6 delta = -(h + prior_information).ldlt().solve(g + prior_information * pe);
    result.pose = apply(delta, result.pose);
    result.iterations = iteration + 1;
    if (delta.norm() < o.convergence) break;
  }
  return result;
}

}  // namespace hisc::odometry
