#pragma once
// The current sensor metadata, replaced when the sensor is (re)configured; readers check the version cheaply.
#include <atomic>
#include <cstdint>
#include <mutex>

#include "capture/sensor_metadata.hpp"

namespace hisc::capture {

class MetadataHolder {
 public:
  void set(MetadataPtr m) {
    std::lock_guard<std::mutex> lock(mutex_);
    current_ = std::move(m);
    version_.fetch_add(1, std::memory_order_release);
  }
  MetadataPtr get() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return current_;
  }
  uint64_t version() const { return version_.load(std::memory_order_acquire); }

 private:
  mutable std::mutex mutex_;
  MetadataPtr current_;
  std::atomic<uint64_t> version_{0};
};

}  // namespace hisc::capture
