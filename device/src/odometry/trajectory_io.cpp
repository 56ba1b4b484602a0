#include "odometry/trajectory_io.hpp"

#include <cerrno>
#include <cstring>

#include "io/error.hpp"

namespace hisc::odometry {

TrajectoryWriter::TrajectoryWriter(const std::string& path, Format format) : path_(path), format_(format) {
  file_ = std::fopen(path.c_str(), "w");
  if (!file_) throw file_error(path, std::string("cannot write: ") + std::strerror(errno));
}

TrajectoryWriter::~TrajectoryWriter() {
  if (file_) std::fclose(file_);
}

void TrajectoryWriter::write(int64_t time_ns, const Pose& pose) {
  const Vec3 t = pose.translation();
  if (format_ == Format::tum) {
    const Eigen::Quaterniond q(pose.linear());
    std::fprintf(file_, "%lld.%09lld %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n", (long long)(time_ns / 1'000'000'000),
                 (long long)(time_ns % 1'000'000'000), t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    return;
  }
  const Mat3 r = pose.linear();
  std::fprintf(file_, "%.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e\n", r(0, 0), r(0, 1), r(0, 2),
               t.x(), r(1, 0), r(1, 1), r(1, 2), t.y(), r(2, 0), r(2, 1), r(2, 2), t.z());
}

void TrajectoryWriter::close() {
  if (!file_) return;
  const bool failed = std::ferror(file_) != 0;
  const bool close_failed = std::fclose(file_) != 0;
  file_ = nullptr;
  if (failed || close_failed) throw file_error(path_, "write failed (disk full?)");
}

}  // namespace hisc::odometry
