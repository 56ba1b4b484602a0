#include "capture/udp_receiver.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <algorithm>
#include <cstring>

#include "io/error.hpp"

namespace hisc::capture {

namespace {

constexpr int64_t kTightOffsetNs = 10000;  // a reading of the clocks' offset good to 10 us
constexpr size_t kControlBytes = CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(uint32_t)) + 64;

[[noreturn]] void fail(int port, const std::string& what) {
  throw Error("UDP port " + std::to_string(port) + ": " + what + " (" + std::strerror(errno) + ")");
}

}  // namespace

UdpSocket open_udp_socket(const std::string& address, int port, int buffer_bytes) {
  UdpSocket s;
  s.port = port;
  s.fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (s.fd < 0) fail(port, "cannot create a socket");
  const int one = 1;
  if (setsockopt(s.fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) != 0) fail(port, "no SO_TIMESTAMPNS");
  setsockopt(s.fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one);
  // SO_RCVBUFFORCE passes net.core.rmem_max when the process has CAP_NET_ADMIN; otherwise the capped request.
  if (setsockopt(s.fd, SOL_SOCKET, SO_RCVBUFFORCE, &buffer_bytes, sizeof buffer_bytes) != 0)
    setsockopt(s.fd, SOL_SOCKET, SO_RCVBUF, &buffer_bytes, sizeof buffer_bytes);
  socklen_t len = sizeof s.buffer_bytes;
  getsockopt(s.fd, SOL_SOCKET, SO_RCVBUF, &s.buffer_bytes, &len);
  s.buffer_bytes /= 2;  // the kernel reports twice what it grants for data (the rest is its bookkeeping)

  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(uint16_t(port));
  if (inet_pton(AF_INET, address.c_str(), &addr.sin_addr) != 1) {
    close(s.fd);
    errno = EINVAL;
    fail(port, "bind address \"" + address + "\" is not an IPv4 address");
  }
  if (bind(s.fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const int e = errno;
    close(s.fd);
    errno = e;
    fail(port, "cannot bind " + address);
  }
  return s;
}

void close_udp_socket(UdpSocket& socket) {
  if (socket.fd >= 0) close(socket.fd);
  socket.fd = -1;
}

std::string address_text(const sockaddr_in& address) {
  char text[INET_ADDRSTRLEN] = "?";
  inet_ntop(AF_INET, &address.sin_addr, text, sizeof text);
  return std::string(text) + ":" + std::to_string(ntohs(address.sin_port));
}

BatchReceiver::BatchReceiver(int batch, size_t datagram_bytes)
    : datagram_bytes_(datagram_bytes),
      buffers_(size_t(batch) * datagram_bytes),
      controls_(size_t(batch) * kControlBytes),
      headers_(size_t(batch)),
      iovecs_(size_t(batch)),
      addresses_(size_t(batch)),
      received_(size_t(batch)) {}

int BatchReceiver::receive(const UdpSocket& socket) {
  const size_t batch = headers_.size();
  for (size_t i = 0; i < batch; ++i) {
    iovecs_[i] = {buffers_.data() + i * datagram_bytes_, datagram_bytes_};
    msghdr& h = headers_[i].msg_hdr;
    h = {};
    h.msg_name = &addresses_[i];
    h.msg_namelen = sizeof(sockaddr_in);
    h.msg_iov = &iovecs_[i];
    h.msg_iovlen = 1;
    h.msg_control = controls_.data() + i * kControlBytes;
    h.msg_controllen = kControlBytes;
  }
  const int n = recvmmsg(socket.fd, headers_.data(), unsigned(batch), MSG_DONTWAIT, nullptr);
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return 0;
    fail(socket.port, "receive failed");
  }
  // The tightest of three readings of the clocks' offset; a reading stretched by preemption (a loaded machine)
  // is not taken when a tight one is known: the offset itself only drifts by NTP's slew, microseconds a second.
  ClockOffset fresh = sample_clock_offset();
  for (int i = 0; i < 2; ++i) {
    const ClockOffset again = sample_clock_offset();
    if (again.uncertainty_ns < fresh.uncertainty_ns) fresh = again;
  }
  if (!have_offset_ || fresh.uncertainty_ns <= kTightOffsetNs || fresh.uncertainty_ns <= offset_.uncertainty_ns) {
    offset_ = fresh;
    have_offset_ = true;
  }
  const ClockOffset offset = offset_;
  int64_t& last_mono = last_mono_ns_[socket.fd];
  kernel_drops_ = 0;
  const int64_t read_real = real_now_ns();
  for (int i = 0; i < n; ++i) {
    msghdr& h = headers_[size_t(i)].msg_hdr;
    ReceivedDatagram& d = received_[size_t(i)];
    d.data = static_cast<const uint8_t*>(iovecs_[size_t(i)].iov_base);
    d.size = headers_[size_t(i)].msg_len;
    d.truncated = h.msg_flags & MSG_TRUNC;
    d.from = addresses_[size_t(i)];
    d.host_real_ns = read_real;
    for (cmsghdr* c = CMSG_FIRSTHDR(&h); c; c = CMSG_NXTHDR(&h, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        d.host_real_ns = int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        uint32_t drops;
        std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
        kernel_drops_ = std::max(kernel_drops_, drops);
      }
    }
    // Arrival order is kept on the monotonic clock even if the offset moved by its read noise between batches.
    d.host_mono_ns = std::max(realtime_to_mono(d.host_real_ns, offset), last_mono);
    last_mono = d.host_mono_ns;
  }
  return n;
}

}  // namespace hisc::capture
