#pragma once
// The seam for the odometry thread (issue 6): it is handed every lidar, IMU and PN Studio datagram as received, and publishes
// (and logs) its poses through the daemon. Listeners run on the receiving thread: they must copy what they keep
// and return at once (push into their own queue); they may not block.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>

#include "capture/messages.hpp"
#include "capture/sensor_metadata.hpp"

namespace hisc::capture {

enum class PacketKind { lidar, imu, mocap };

struct SensorPacket {
  PacketKind kind = PacketKind::lidar;
  const uint8_t* data = nullptr;  // valid only during the call
  size_t size = 0;
  bool valid = false;             // passed the packet checks of the current metadata
  int64_t host_mono_ns = 0, host_real_ns = 0;
  MetadataPtr metadata;           // the metadata the packet was checked against; null while there is none
  int64_t avatar_index = -1;      // mocap: the performer's avatar (split-frame pieces: their frame's), -1 if none
};

using PacketListener = std::function<void(const SensorPacket&)>;

// What the odometry (or any helper thread in the daemon) sends back: an encoded LCM message, published on the
// bus and, while recording, logged. Safe to call from any thread.
class MessageSink {
 public:
  virtual ~MessageSink() = default;
  virtual void send(const char* channel, SharedBytes encoded, int64_t host_real_ns) = 0;
};

}  // namespace hisc::capture
