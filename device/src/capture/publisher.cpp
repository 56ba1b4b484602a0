#include "capture/publisher.hpp"

#include "io/error.hpp"

namespace hisc::capture {

Publisher::Publisher(const std::string& url, int64_t queue_bytes) : queue_bytes_(queue_bytes) {
  if (url.empty()) return;
  lcm_ = lcm_create(url.c_str());
  if (!lcm_) throw Error("lcm_url " + url + ": LCM cannot be set up on it");
  thread_ = std::thread([this] { run(); });
}

Publisher::~Publisher() {
  if (!lcm_) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    quit_ = true;
  }
  cv_.notify_all();
  thread_.join();
  lcm_destroy(lcm_);
}

void Publisher::publish(const char* channel, SharedBytes data) {
  if (!lcm_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  const int64_t size = int64_t(data->size());
  if (queued_bytes_ + size > queue_bytes_) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  queued_bytes_ += size;
  queue_.emplace_back(channel, std::move(data));
  cv_.notify_one();
}

void Publisher::run() {
  std::deque<std::pair<const char*, SharedBytes>> batch;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return quit_ || !queue_.empty(); });
      if (quit_ && queue_.empty()) return;
      batch.swap(queue_);
      queued_bytes_ = 0;
    }
    for (const auto& [channel, data] : batch)
      if (lcm_publish(lcm_, channel, data->data(), unsigned(data->size())) != 0)
        failed_.fetch_add(1, std::memory_order_relaxed);
    batch.clear();
  }
}

}  // namespace hisc::capture
