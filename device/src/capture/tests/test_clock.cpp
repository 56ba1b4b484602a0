#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <thread>

#include "capture/clock.hpp"
#include "capture/udp_receiver.hpp"
#include "io/error.hpp"

namespace hisc::capture {
namespace {

TEST(Clock, OffsetMovesRealtimeOntoMonotonic) {
  const ClockOffset c = sample_clock_offset();
  EXPECT_GE(c.uncertainty_ns, 0);
  EXPECT_LT(c.uncertainty_ns, 1'000'000);
  const int64_t mono_before = mono_now_ns();
  const int64_t converted = realtime_to_mono(real_now_ns(), c);
  const int64_t mono_after = mono_now_ns();
  EXPECT_GE(converted, mono_before - 1'000'000);
  EXPECT_LE(converted, mono_after + 1'000'000);
  EXPECT_EQ(realtime_to_mono(1000, {-300, 0}), 700);
}

TEST(Clock, DatagramsCarryTheKernelReceiveTimeOnBothClocks) {
  UdpSocket s = open_udp_socket("127.0.0.1", 0, 1 << 20);
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  ASSERT_EQ(getsockname(s.fd, reinterpret_cast<sockaddr*>(&addr), &len), 0);
  EXPECT_GT(s.buffer_bytes, 0);
  const int out = socket(AF_INET, SOCK_DGRAM, 0);
  const ClockOffset offset_before = sample_clock_offset();
  const int64_t mono_sent = mono_now_ns();
  for (uint8_t i = 0; i < 3; ++i) ASSERT_EQ(sendto(out, &i, 1, 0, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 1);
  // Read well after the arrival: the stamps must be the arrival's, not the read's.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  BatchReceiver r(8, 2048);
  ASSERT_EQ(r.receive(s), 3);
  const int64_t mono_read = mono_now_ns();
  const ClockOffset offset_after = sample_clock_offset();
  const int64_t clocks_apart = -offset_after.offset_ns;  // not two bare reads: a preemption between them
  // The kernel stamps on the realtime clock; a step of it (NTP, the VM's host) moves every stamp taken before it.
  const int64_t stepped = offset_after.offset_ns - offset_before.offset_ns;
  if (std::abs(stepped) > 10'000'000) {
    close(out);
    close_udp_socket(s);
    GTEST_SKIP() << "the realtime clock was stepped by " << stepped / 1'000'000 << " ms during the test";
  }
  for (int i = 0; i < 3; ++i) {
    const auto& d = r.datagram(i);
    ASSERT_EQ(d.size, 1u);
    EXPECT_EQ(d.data[0], i);
    EXPECT_GE(d.host_mono_ns, mono_sent);
    EXPECT_LT(d.host_mono_ns, mono_read - 100'000'000);
    EXPECT_NEAR(double(d.host_real_ns - d.host_mono_ns), double(clocks_apart), 1e6);  // the same instant
    EXPECT_EQ(address_text(d.from).rfind("127.0.0.1:", 0), 0u);
  }
  EXPECT_EQ(r.receive(s), 0);
  close(out);
  close_udp_socket(s);
}

TEST(Clock, APortInUseIsAClearError) {
  UdpSocket a = open_udp_socket("127.0.0.1", 0, 65536);
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  getsockname(a.fd, reinterpret_cast<sockaddr*>(&addr), &len);
  const int port = ntohs(addr.sin_port);
  try {
    open_udp_socket("127.0.0.1", port, 65536);
    FAIL() << "a second socket bound the same port";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("UDP port " + std::to_string(port) + ": cannot bind", 0), 0u) << e.what();
  }
  close_udp_socket(a);
}

}  // namespace
}  // namespace hisc::capture
