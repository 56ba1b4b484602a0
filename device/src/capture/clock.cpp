#include "capture/clock.hpp"

#include <time.h>

#include <cstdint>

namespace hisc::capture {

namespace {
int64_t read_ns(clockid_t id) {
  timespec ts;
  clock_gettime(id, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
}  // namespace

int64_t mono_now_ns() { return read_ns(CLOCK_MONOTONIC); }
int64_t real_now_ns() { return read_ns(CLOCK_REALTIME); }

ClockOffset sample_clock_offset() {
  // The tightest of a few readings: a thread preempted between two clock reads would put milliseconds between them.
  ClockOffset best{0, INT64_MAX};
  for (int k = 0; k < 4; ++k) {
    const int64_t real_before = read_ns(CLOCK_REALTIME);
    const int64_t mono = read_ns(CLOCK_MONOTONIC);
    const int64_t real_after = read_ns(CLOCK_REALTIME);
    const ClockOffset c{mono - (real_before + (real_after - real_before) / 2), (real_after - real_before) / 2};
    if (c.uncertainty_ns < best.uncertainty_ns) best = c;
  }
  return best;
}

}  // namespace hisc::capture
