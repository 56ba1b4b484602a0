#pragma once
// The lidar, IMU and PN Studio datagrams of a capture log, timed by their host receive time (host_mono_ns).
#include <memory>
#include <string>

#include "io/lcm_log_reader.hpp"
#include "replay/outgoing.hpp"

namespace hisc::replay {

class LogSource : public Source {
 public:
  explicit LogSource(std::string path);
  bool next(Outgoing& out) override;
  void rewind() override;
  uint64_t skipped() const { return skipped_; }  // events of other channels (metadata, status, odometry)

 private:
  std::string path_;
  std::unique_ptr<io::LcmLogReader> reader_;
  io::LcmEvent event_;
  int64_t first_ns_ = -1;
  uint64_t skipped_ = 0;
};

}  // namespace hisc::replay
