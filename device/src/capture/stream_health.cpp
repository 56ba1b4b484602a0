#include "capture/stream_health.hpp"

namespace hisc::capture {

void update_rate(StreamHealth& s, int64_t now_mono_ns, int64_t window_ns) {
  const int64_t count = s.count.load(std::memory_order_relaxed);
  if (s.window_start_ns == 0) {
    s.window_start_ns = now_mono_ns;
    s.window_start_count = count;
    return;
  }
  const int64_t elapsed = now_mono_ns - s.window_start_ns;
  if (elapsed < window_ns) return;
  s.rate_hz.store(double(count - s.window_start_count) * 1e9 / double(elapsed), std::memory_order_relaxed);
  s.window_start_ns = now_mono_ns;
  s.window_start_count = count;
}

StreamSnapshot snapshot(const StreamHealth& s, int64_t now_mono_ns, int64_t timeout_ns) {
  StreamSnapshot out;
  out.name = s.name;
  out.rate_hz = s.rate_hz.load(std::memory_order_relaxed);
  out.count = s.count.load(std::memory_order_relaxed);
  out.bytes = s.bytes.load(std::memory_order_relaxed);
  out.gaps = s.gaps.load(std::memory_order_relaxed);
  out.drops = s.drops.load(std::memory_order_relaxed);
  out.rejected = s.rejected.load(std::memory_order_relaxed);
  out.last_mono_ns = s.last_mono_ns.load(std::memory_order_relaxed);
  out.alive = out.last_mono_ns != 0 && now_mono_ns - out.last_mono_ns <= timeout_ns;
  if (!out.alive) out.rate_hz = 0;
  return out;
}

}  // namespace hisc::capture
