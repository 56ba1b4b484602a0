#pragma once
// The daemon's odometry thread (issue 6): fed through the seam with every lidar, IMU and PN Studio datagram, it
// assembles the Ouster frames, runs the odometry on them, publishes each pose on ODOMETRY, grows the phone's live
// map, and runs the sync jump detectors on the LiDAR height and on each performer's hips height (SYNC). When it
// falls behind it skips scans (the log is not affected: the receiver logs every datagram itself).
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "capture/live_map.hpp"
#include "capture/odometry_seam.hpp"
#include "capture/rig_config.hpp"

namespace hisc::capture {

struct LiveOdometryOptions {
  size_t max_queued_bytes = size_t(64) << 20;  // about 1.5 s of 1024x20 lidar packets; more are not queued
  int64_t mocap_frame_ns = 10000000;           // PN Studio's frame counter ticks at 100 Hz: the suit's clock
  double tilt_down_deg = 45.0;                 // the mount's (rig file), for the mask of the wearer's body
};

class LiveOdometry {
 public:
  LiveOdometry(MessageSink& sink, LiveMap& map, std::vector<Performer> performers, LiveOdometryOptions options = {});
  ~LiveOdometry();
  LiveOdometry(const LiveOdometry&) = delete;
  LiveOdometry& operator=(const LiveOdometry&) = delete;

  // For Daemon::add_packet_listener: copies the datagram into the queue and returns.
  PacketListener listener();
  void start();
  void stop();  // joins the thread; later packets are ignored

 private:
  struct Item {
    PacketKind kind;
    std::vector<uint8_t> bytes;
    int64_t host_mono_ns;
    MetadataPtr metadata;
    int64_t avatar_index;
  };
  struct Worker;

  void enqueue(const SensorPacket& packet);
  const Performer* performer_of(int64_t avatar_index) const;
  void run();

  MessageSink& sink_;
  LiveMap& map_;
  std::vector<Performer> performers_;
  LiveOdometryOptions options_;

  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<Item> queue_;
  size_t queued_bytes_ = 0;
  int queued_lidar_ = 0;  // lidar packets in the queue
  bool quit_ = false, stopped_ = false;
  std::thread thread_;
};

}  // namespace hisc::capture
