#pragma once
// The LCM messages the daemon publishes and logs (common/README.md), encoded once for both.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "io/datagram.hpp"

namespace hisc::capture {

using Bytes = io::Bytes;
using SharedBytes = std::shared_ptr<const Bytes>;

constexpr const char* kChannelLidar = "OUSTER_LIDAR";
constexpr const char* kChannelImu = "OUSTER_IMU";
constexpr const char* kChannelMetadata = "OUSTER_METADATA";
constexpr const char* kChannelMocap = "MOCAP";
constexpr const char* kChannelStatus = "STATUS";
constexpr const char* kChannelOdometry = "ODOMETRY";
constexpr const char* kChannelSync = "SYNC";

struct Stamp {
  int64_t host_mono_ns = 0, host_real_ns = 0;
};

struct MocapHeaderFields {
  int32_t avatar_index = -1;
  std::string avatar_name;
  int64_t frame_index = -1;
};

// One encoded message, on its channel, stamped for the log with the host realtime in microseconds.
struct Event {
  const char* channel = "";
  int stream = -1;  // index into the daemon's streams, -1 for messages that are not datagrams
  int64_t timestamp_us = 0;
  SharedBytes data;
};

SharedBytes encode_raw_packet(const Stamp& stamp, int64_t seq, int port, const std::string& source,
                              const uint8_t* data, size_t size);
SharedBytes encode_mocap(const Stamp& stamp, int64_t seq, int port, const std::string& source,
                         const MocapHeaderFields& header, const uint8_t* data, size_t size);
SharedBytes encode_metadata(const Stamp& stamp, const std::string& sensor, const std::string& serial,
                            int64_t init_id, const std::string& json);

// The encoded form of any generated LCM type.
template <typename Msg>
SharedBytes encode_message(const Msg& msg) {
  auto out = std::make_shared<Bytes>(size_t(msg.getEncodedSize()));
  msg.encode(out->data(), 0, int(out->size()));
  return out;
}

}  // namespace hisc::capture
