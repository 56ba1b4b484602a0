#pragma once
// The daemon's streams in reporting order: ouster_lidar, ouster_imu, mocap/<performer> for each performer of the
// rig, and mocap/other (datagrams on the PN Studio port that name no performer or cannot be read).
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "capture/manifest.hpp"
#include "capture/rig_config.hpp"
#include "capture/stream_health.hpp"

namespace hisc::capture {

struct Streams {
  std::vector<std::unique_ptr<StreamHealth>> all;
  std::unordered_map<int64_t, int> by_avatar;  // avatar index -> stream
  int lidar = 0, imu = 1, other_mocap = 0;

  int mocap_stream(int64_t avatar_index) const {
    const auto it = by_avatar.find(avatar_index);
    return it == by_avatar.end() ? other_mocap : it->second;
  }
  std::vector<std::string> names() const;
  std::vector<StreamTotals> totals() const;  // cumulative gaps and drops; count = datagrams received
};

Streams make_streams(const CaptureConfig& config);

}  // namespace hisc::capture
