#pragma once
// The receiving thread: one epoll over the lidar, IMU and PN Studio sockets; every datagram is stamped, checked
// for gaps, encoded once, queued for the log, published on LCM and handed to the packet listeners.
#include <array>
#include <atomic>
#include <optional>
#include <vector>

#include "capture/gap_counter.hpp"
#include "capture/log_writer.hpp"
#include "capture/metadata_holder.hpp"
#include "capture/mocap_attribution.hpp"
#include "capture/odometry_seam.hpp"
#include "capture/publisher.hpp"
#include "capture/streams.hpp"
#include "capture/udp_receiver.hpp"
#include "ouster/imu_packet.hpp"

namespace hisc::capture {

struct ReceiverSockets {
  UdpSocket lidar, imu, mocap;
};

class Receiver {
 public:
  Receiver(ReceiverSockets sockets, Streams& streams, LogWriter& writer, Publisher& publisher,
           MetadataHolder& metadata, MocapForms forms, std::vector<PacketListener> listeners);
  ~Receiver();
  Receiver(const Receiver&) = delete;
  Receiver& operator=(const Receiver&) = delete;

  void run();   // until stop(), then reads what is left; throws hisc::Error on a socket failure
  void stop();  // from any thread

 private:
  enum Socket { kLidar = 0, kImu = 1, kMocap = 2 };
  bool drain(Socket which);  // true when it read anything
  void handle_ouster(Socket which, const ReceivedDatagram& d);
  void handle_mocap(const ReceivedDatagram& d);
  void emit(int stream, const char* channel, int64_t real_ns, SharedBytes data);
  void refresh_metadata();
  int64_t next_seq(int stream);

  std::array<UdpSocket, 3> sockets_;
  std::array<uint32_t, 3> kernel_drops_{};
  Streams& streams_;
  LogWriter& writer_;
  Publisher& publisher_;
  MetadataHolder& metadata_;
  std::vector<PacketListener> listeners_;
  int epoll_fd_ = -1, wake_fd_ = -1;
  std::atomic<bool> stopping_{false};

  BatchReceiver batch_;
  MocapAttributor attributor_;
  MetadataPtr current_;
  ouster::PacketFormat check_format_;  // current_'s format without the CRC check
  std::vector<ouster::ImuSample> imu_samples_;
  uint64_t metadata_version_ = 0, generation_ = 0;
  std::optional<LidarGaps> lidar_gaps_;
  std::optional<TimestampGaps> imu_gaps_;
  std::vector<SequenceGaps> mocap_gaps_;  // per stream
  std::vector<int64_t> seq_;              // per stream, from 0 in each session
};

}  // namespace hisc::capture
