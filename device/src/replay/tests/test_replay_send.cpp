// Sending: every datagram reaches its stream's port on 127.0.0.1 in order, byte for byte, with sendmmsg batches.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <map>

#include "replay/pacer.hpp"
#include "replay/tests/list_source.hpp"

using namespace hisc;
using namespace hisc::replay;
using hisc::replay::test_support::ListSource;

namespace {

struct Receiver {
  int fd;
  uint16_t port;
  Receiver() {
    fd = socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    int size = 8 << 20;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
    bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
    timeval timeout{1, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  }
  ~Receiver() { close(fd); }
  std::vector<io::Bytes> drain() {
    std::vector<io::Bytes> out;
    uint8_t buf[70000];
    for (ssize_t n; (n = recv(fd, buf, sizeof buf, MSG_DONTWAIT)) >= 0;) out.emplace_back(buf, buf + n);
    return out;
  }
};


}  // namespace

TEST(Pacer, SendsEveryDatagramToItsPortInOrder) {
  Receiver lidar, imu, mocap;
  std::vector<Outgoing> items;
  std::map<Stream, std::vector<io::Bytes>> expected;
  for (int i = 0; i < 600; ++i) {
    const Stream s = i % 3 == 0 ? Stream::imu : i % 5 == 0 ? Stream::mocap : Stream::lidar;
    io::Bytes payload(s == Stream::lidar ? 24896 : 48 + i % 7, uint8_t(i));
    payload[0] = uint8_t(i >> 8);
    items.push_back({int64_t(i) * 1000, s, payload});
    expected[s].push_back(payload);
  }
  std::vector<std::unique_ptr<Source>> sources;
  sources.push_back(std::make_unique<ListSource>(items));
  Timeline timeline(std::move(sources), false);
  UdpSender sender("127.0.0.1", Ports{lidar.port, imu.port, mocap.port});
  std::atomic<bool> stop{false};
  PaceOptions options;
  options.speed = 0;
  options.max_batch = 16;
  const PaceStats stats = pace(timeline, sender, options, stop);
  EXPECT_EQ(stats.total(), 600u);
  EXPECT_EQ(stats.sent[size_t(Stream::lidar)], expected[Stream::lidar].size());
  EXPECT_GE(stats.batches, 600u / 16);
  EXPECT_EQ(lidar.drain(), expected[Stream::lidar]);
  EXPECT_EQ(imu.drain(), expected[Stream::imu]);
  EXPECT_EQ(mocap.drain(), expected[Stream::mocap]);
}

TEST(Pacer, StopsAtTheWallClockDuration) {
  Receiver lidar;
  std::vector<Outgoing> items{{0, Stream::lidar, {1}}, {int64_t(10e9), Stream::lidar, {2}}};
  std::vector<std::unique_ptr<Source>> sources;
  sources.push_back(std::make_unique<ListSource>(items));
  Timeline timeline(std::move(sources), false);
  UdpSender sender("127.0.0.1", Ports{lidar.port, lidar.port, lidar.port});
  std::atomic<bool> stop{false};
  PaceOptions options;
  options.duration_s = 0.2;
  const PaceStats stats = pace(timeline, sender, options, stop);
  EXPECT_EQ(stats.total(), 1u);
  EXPECT_EQ(lidar.drain(), (std::vector<io::Bytes>{{1}}));
}

TEST(Pacer, AsFastAsPossibleStillStopsAtTheDuration) {
  Receiver lidar;
  std::vector<std::unique_ptr<Source>> sources;
  sources.push_back(std::make_unique<ListSource>(std::vector<Outgoing>{{0, Stream::lidar, {1}}}));
  Timeline timeline(std::move(sources), true);
  UdpSender sender("127.0.0.1", Ports{lidar.port, lidar.port, lidar.port});
  std::atomic<bool> stop{false};
  PaceOptions options;
  options.speed = 0;
  options.duration_s = 0.2;
  const PaceStats stats = pace(timeline, sender, options, stop);
  EXPECT_GT(stats.total(), 1u);
  EXPECT_GE(stats.wall_s, 0.2);
  EXPECT_GT(stats.loops, 0);
}
