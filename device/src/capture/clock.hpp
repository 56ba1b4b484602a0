#pragma once
// Host clocks in nanoseconds, and the kernel's realtime receive stamps moved onto the monotonic clock.
#include <cstdint>

namespace hisc::capture {

int64_t mono_now_ns();
int64_t real_now_ns();

// monotonic = realtime + offset_ns, as measured at one instant.
struct ClockOffset {
  int64_t offset_ns = 0;
  int64_t uncertainty_ns = 0;  // half the time the measurement took
};

// SO_TIMESTAMPNS stamps arrive on CLOCK_REALTIME only. Both clocks tick at the same (NTP-slewed) rate, so their
// difference, read once per batch right after the batch arrived, converts the batch's stamps to within the read's
// own duration; only a step of the realtime clock between a packet's arrival and this read (a few ms at most)
// could shift them, and that is what a monotonic stamp is for. The realtime clock is read on both sides of the
// monotonic one and averaged.
ClockOffset sample_clock_offset();

inline int64_t realtime_to_mono(int64_t real_ns, const ClockOffset& c) { return real_ns + c.offset_ns; }

}  // namespace hisc::capture
