#pragma once
// UDP sockets with a large receive buffer, read in batches (recvmmsg) with the kernel's receive stamp of each
// datagram and the socket's count of datagrams the kernel dropped.
#include <netinet/in.h>
#include <sys/socket.h>

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "capture/clock.hpp"

namespace hisc::capture {

struct UdpSocket {
  int fd = -1;
  int port = 0;
  int buffer_bytes = 0;  // what the kernel granted
};

// Binds address:port (non-blocking, SO_TIMESTAMPNS, SO_RXQ_OVFL; no SO_REUSEADDR, so a second daemon fails to
// bind) and asks for buffer_bytes of receive buffer, with SO_RCVBUFFORCE where the process may. Throws
// hisc::Error naming the port.
UdpSocket open_udp_socket(const std::string& address, int port, int buffer_bytes);
void close_udp_socket(UdpSocket& socket);

struct ReceivedDatagram {
  const uint8_t* data = nullptr;
  size_t size = 0;
  bool truncated = false;  // longer than the buffer (never for UDP under 64 KiB)
  int64_t host_real_ns = 0;
  int64_t host_mono_ns = 0;
  sockaddr_in from{};
};

std::string address_text(const sockaddr_in& address);  // "a.b.c.d:port"

class BatchReceiver {
 public:
  explicit BatchReceiver(int batch = 64, size_t datagram_bytes = 65536);

  // Reads what is waiting (up to the batch size) without blocking; 0 when nothing is. Stamps each datagram with
  // its kernel receive time (or the read time when the kernel gave none). Throws hisc::Error on a socket error.
  int receive(const UdpSocket& socket);
  const ReceivedDatagram& datagram(int i) const { return received_[size_t(i)]; }
  // The socket's cumulative kernel drop count as the last batch reported it (SO_RXQ_OVFL); 0 when it did not
  // (the kernel attaches it only once it has dropped something).
  uint32_t kernel_drops() const { return kernel_drops_; }

 private:
  size_t datagram_bytes_;
  std::vector<uint8_t> buffers_;
  std::vector<uint8_t> controls_;
  std::vector<mmsghdr> headers_;
  std::vector<iovec> iovecs_;
  std::vector<sockaddr_in> addresses_;
  std::vector<ReceivedDatagram> received_;
  uint32_t kernel_drops_ = 0;
  ClockOffset offset_;
  bool have_offset_ = false;
  std::unordered_map<int, int64_t> last_mono_ns_;  // per socket
};

}  // namespace hisc::capture
