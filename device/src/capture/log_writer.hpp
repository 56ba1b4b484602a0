#pragma once
// The writer thread: a bounded queue that receivers never wait on (a full queue drops and counts), a session that
// reaches the disk every flush interval, the manifest every few seconds, and a clean stop below the free-space limit.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "capture/log_session.hpp"
#include "capture/manifest.hpp"

namespace hisc::capture {

struct WriterConfig {
  std::string output_dir;
  SessionLimits limits;
  int64_t flush_ns = 500000000;
  int64_t min_free_bytes = 0;
  int64_t queue_bytes = int64_t(256) << 20;  // about 2 s of three OS1-128s at 1024x20
  nlohmann::json rig;
  std::vector<std::string> stream_names;
};

struct WriterStatus {
  bool recording = false;
  std::string session, session_dir, log_file;
  int64_t start_mono_ns = 0, log_bytes = 0, free_bytes = -1;
  double remaining_s = -1;  // -1: unknown (nothing written yet)
  std::string stop_reason, message;  // of the last stop
};

enum class Push { queued, not_recording, full };

class LogWriter {
 public:
  // Cumulative gaps and drops per stream (in stream_names order), for the manifest.
  using TotalsFn = std::function<std::vector<StreamTotals>()>;
  LogWriter(WriterConfig config, TotalsFn totals);
  ~LogWriter();

  // Starts a new session; "" on success (or when already recording), else why not.
  std::string start(MetadataPtr metadata);
  // Writes what is queued, closes the files and the manifest. reason: "request", "shutdown", "disk_full", ...
  void stop(const std::string& reason, const std::string& message = "");
  Push push(Event&& event);
  void set_metadata(MetadataPtr metadata);
  WriterStatus status() const;
  bool recording() const { return recording_.load(std::memory_order_relaxed); }
  // Changes at every start: receivers restart their per-stream sequence numbers from 0 for the new session.
  uint64_t generation() const { return generation_.load(std::memory_order_acquire); }

 private:
  void run();
  void write_batch(std::deque<Event>& batch, int64_t mono_ns);
  void periodic(int64_t mono_ns);
  void finish(const std::string& reason, const std::string& message);  // session_mutex_ held
  std::vector<StreamTotals> session_totals() const;
  void update_status();

  WriterConfig config_;
  TotalsFn totals_;
  std::atomic<bool> recording_{false};
  std::atomic<bool> quit_{false};
  std::atomic<uint64_t> generation_{0};

  mutable std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::deque<Event> queue_;
  int64_t queued_bytes_ = 0;

  std::mutex session_mutex_;  // the session and everything below
  std::unique_ptr<LogSession> session_;
  std::vector<StreamTotals> baseline_;
  int64_t start_mono_ns_ = 0, last_sync_ns_ = 0, last_check_ns_ = 0, last_manifest_ns_ = 0;
  int64_t bytes_at_check_ = 0;
  double remaining_s_ = -1;
  int64_t free_bytes_ = -1;

  mutable std::mutex status_mutex_;
  WriterStatus status_;
  std::thread thread_;
};

}  // namespace hisc::capture
