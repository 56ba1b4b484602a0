#include "replay/udp_sender.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <thread>

#include "io/error.hpp"

namespace hisc::replay {

namespace {

in_addr resolve(const std::string& host) {
  in_addr a{};
  if (inet_pton(AF_INET, host.c_str(), &a) == 1) return a;
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &res) != 0 || !res)
    throw Error("hisc-replay: cannot resolve host '" + host + "'");
  a = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
  freeaddrinfo(res);
  return a;
}

}  // namespace

const char* name(Stream s) { return s == Stream::lidar ? "lidar" : s == Stream::imu ? "imu" : "mocap"; }

UdpSender::UdpSender(const std::string& host, Ports ports, int send_buffer_bytes) {
  fd_ = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) throw Error(std::string("hisc-replay: no UDP socket: ") + std::strerror(errno));
  const int one = 1;
  setsockopt(fd_, SOL_SOCKET, SO_BROADCAST, &one, sizeof one);  // PN Studio broadcasts; a test may too
  setsockopt(fd_, SOL_SOCKET, SO_SNDBUF, &send_buffer_bytes, sizeof send_buffer_bytes);
  const in_addr addr = resolve(host);
  for (Stream s : {Stream::lidar, Stream::imu, Stream::mocap}) {
    sockaddr_in& to = to_[size_t(s)];
    to.sin_family = AF_INET;
    to.sin_addr = addr;
    to.sin_port = htons(ports.of(s));
  }
}

UdpSender::~UdpSender() {
  if (fd_ >= 0) close(fd_);
}

void UdpSender::send(const std::vector<Outgoing>& batch) {
  std::vector<mmsghdr> msgs(batch.size());
  std::vector<iovec> iov(batch.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    iov[i].iov_base = const_cast<uint8_t*>(batch[i].payload.data());
    iov[i].iov_len = batch[i].payload.size();
    msghdr& h = msgs[i].msg_hdr;
    h = msghdr{};
    h.msg_name = &to_[size_t(batch[i].stream)];
    h.msg_namelen = sizeof(sockaddr_in);
    h.msg_iov = &iov[i];
    h.msg_iovlen = 1;
  }
  for (size_t done = 0; done < msgs.size();) {
    const int n = sendmmsg(fd_, msgs.data() + done, unsigned(msgs.size() - done), 0);
    ++calls_;
    if (n > 0) {
      done += size_t(n);
    } else if (errno == EAGAIN || errno == ENOBUFS || errno == EINTR || errno == ECONNREFUSED) {
      std::this_thread::yield();  // a full buffer, or an earlier ICMP error reported once: send it again
    } else {
      throw Error(std::string("hisc-replay: sendmmsg failed: ") + std::strerror(errno));
    }
  }
}

}  // namespace hisc::replay
