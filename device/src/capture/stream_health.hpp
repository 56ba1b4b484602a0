#pragma once
// What each stream has done: datagrams, gaps, drops, rejects, last arrival, rate over the last second. Written by
// the receiving thread, read by whoever reports, hence the atomics.
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace hisc::capture {

struct StreamHealth {
  std::string name;
  std::atomic<int64_t> count{0};     // datagrams received
  std::atomic<int64_t> bytes{0};
  std::atomic<int64_t> gaps{0};      // missing sensor packets or frames
  std::atomic<int64_t> drops{0};     // received (or dropped by the kernel) but not logged
  std::atomic<int64_t> rejected{0};  // logged, but not a valid packet of the stream
  std::atomic<int64_t> last_mono_ns{0};
  // Rate over the last whole window, updated by update_rate().
  std::atomic<double> rate_hz{0};
  int64_t window_start_ns = 0, window_start_count = 0;

  explicit StreamHealth(std::string stream_name) : name(std::move(stream_name)) {}
  void record(int64_t mono_ns, size_t size) {
    count.fetch_add(1, std::memory_order_relaxed);
    bytes.fetch_add(int64_t(size), std::memory_order_relaxed);
    last_mono_ns.store(mono_ns, std::memory_order_relaxed);
  }
};

struct StreamSnapshot {
  std::string name;
  double rate_hz = 0;
  int64_t count = 0, bytes = 0, gaps = 0, drops = 0, rejected = 0, last_mono_ns = 0;
  bool alive = false;
};

// Recomputes the rate once the window (1 s) is over; call about once a second.
void update_rate(StreamHealth& s, int64_t now_mono_ns, int64_t window_ns = 1000000000);

// alive: a datagram within timeout_ns of now.
StreamSnapshot snapshot(const StreamHealth& s, int64_t now_mono_ns, int64_t timeout_ns);

// The streams' names in reporting order: ouster_lidar, ouster_imu, mocap/<performer>..., mocap/other.
constexpr const char* kLidarStream = "ouster_lidar";
constexpr const char* kImuStream = "ouster_imu";
constexpr const char* kOtherMocapStream = "mocap/other";

}  // namespace hisc::capture
