#include "replay/pacer.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace hisc::replay {

namespace {

int64_t now_ns() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return int64_t(t.tv_sec) * 1000000000LL + t.tv_nsec;
}

void sleep_until(int64_t deadline_ns) {
  timespec t{time_t(deadline_ns / 1000000000LL), long(deadline_ns % 1000000000LL)};
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr);  // a signal wakes it early: the caller looks again
}

}  // namespace

PaceStats pace(Timeline& timeline, UdpSender& sender, const PaceOptions& o, const std::atomic<bool>& stop,
               const std::function<void(const PaceStats&)>& progress) {
  PaceStats stats;
  const int64_t start = now_ns();
  const int64_t end = o.duration_s > 0 ? start + int64_t(o.duration_s * 1e9) : INT64_MAX;
  const int64_t progress_step = int64_t(o.progress_every_s * 1e9);
  int64_t next_progress = start + progress_step;
  const auto deadline = [&](int64_t recording_ns) {
    return o.speed > 0 ? start + int64_t(double(recording_ns) / o.speed) : start;
  };

  std::vector<Outgoing> batch;
  batch.reserve(o.max_batch);
  Outgoing next;
  bool have = timeline.next(next);
  while (have && !stop.load(std::memory_order_relaxed)) {
    const int64_t due = deadline(next.time_ns);
    int64_t now = now_ns();
    if (due >= end || now >= end) break;
    if (due > now) {
      sleep_until(std::min(due, next_progress));
      now = now_ns();
    }
    // Everything due by now goes in one batch.
    while (have && batch.size() < o.max_batch && deadline(next.time_ns) <= now) {
      const double late_ms = double(now - deadline(next.time_ns)) / 1e6;
      stats.max_late_ms = std::max(stats.max_late_ms, late_ms);
      stats.late_over_1ms += late_ms > 1.0;
      stats.recording_s = double(next.time_ns) / 1e9;
      batch.push_back(std::move(next));
      next = Outgoing{};
      have = timeline.next(next);
    }
    if (!batch.empty()) {
      sender.send(batch);
      for (const Outgoing& g : batch) ++stats.sent[size_t(g.stream)];
      ++stats.batches;
      batch.clear();
    }
    if (progress && now >= next_progress) {
      stats.wall_s = double(now - start) / 1e9;
      stats.loops = timeline.loops_done();
      progress(stats);
      next_progress += progress_step;
    }
  }
  stats.wall_s = double(now_ns() - start) / 1e9;
  stats.loops = timeline.loops_done();
  if (progress) progress(stats);
  return stats;
}

}  // namespace hisc::replay
