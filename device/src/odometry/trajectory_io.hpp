#pragma once
// Trajectories as text: TUM (time x y z qx qy qz qw) and KITTI (the 3x4 matrix, row-major, one pose a line).
#include <cstdio>
#include <string>

#include "odometry/types.hpp"

namespace hisc::odometry {

class TrajectoryWriter {
 public:
  enum class Format { tum, kitti };
  TrajectoryWriter(const std::string& path, Format format);  // throws hisc::Error naming the file
  ~TrajectoryWriter();
  TrajectoryWriter(const TrajectoryWriter&) = delete;
  TrajectoryWriter& operator=(const TrajectoryWriter&) = delete;
  void write(int64_t time_ns, const Pose& pose);
  void close();  // flushes; throws if the disk refused the data

 private:
  std::string path_;
  Format format_;
  std::FILE* file_ = nullptr;
};

}  // namespace hisc::odometry
