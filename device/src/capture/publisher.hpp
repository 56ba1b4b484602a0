#pragma once
// Publishes encoded messages on LCM from its own thread, so that a slow bus never holds up a receiver: a bounded
// queue in front, overflow counted.
#include <lcm/lcm.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <thread>

#include "capture/messages.hpp"

namespace hisc::capture {

class Publisher {
 public:
  // url "" publishes nothing. Throws hisc::Error when LCM cannot be set up on the url.
  explicit Publisher(const std::string& url, int64_t queue_bytes = int64_t(64) << 20);
  ~Publisher();
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  void publish(const char* channel, SharedBytes data);
  int64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
  int64_t failed() const { return failed_.load(std::memory_order_relaxed); }

 private:
  void run();
  lcm_t* lcm_ = nullptr;
  int64_t queue_bytes_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::pair<const char*, SharedBytes>> queue_;
  int64_t queued_bytes_ = 0;
  bool quit_ = false;
  std::atomic<int64_t> dropped_{0}, failed_{0};
  std::thread thread_;
};

}  // namespace hisc::capture
