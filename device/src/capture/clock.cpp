#include "capture/clock.hpp"

#include <time.h>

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
  const int64_t real_before = read_ns(CLOCK_REALTIME);
  const int64_t mono = read_ns(CLOCK_MONOTONIC);
  const int64_t real_after = read_ns(CLOCK_REALTIME);
  const int64_t real_mid = real_before + (real_after - real_before) / 2;
  return {mono - real_mid, (real_after - real_before) / 2};
}

}  // namespace hisc::capture
