#pragma once
// Datagrams to one host, each to its stream's port, in batches of sendmmsg(2).
#include <netinet/in.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "replay/outgoing.hpp"

namespace hisc::replay {

struct Ports {
  uint16_t lidar = 7502, imu = 7503, mocap = 7012;
  uint16_t of(Stream s) const { return s == Stream::lidar ? lidar : s == Stream::imu ? imu : mocap; }
};

class UdpSender {
 public:
  UdpSender(const std::string& host, Ports ports, int send_buffer_bytes = 8 << 20);
  ~UdpSender();
  UdpSender(const UdpSender&) = delete;
  UdpSender& operator=(const UdpSender&) = delete;

  // Sends all, in order; retries while the kernel's buffer is full. Throws hisc::Error on a socket error.
  void send(const std::vector<Outgoing>& batch);
  uint64_t calls() const { return calls_; }

 private:
  int fd_ = -1;
  std::array<sockaddr_in, kStreams> to_{};
  uint64_t calls_ = 0;
};

}  // namespace hisc::replay
