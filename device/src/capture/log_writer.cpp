#include "capture/log_writer.hpp"

#include <cerrno>
#include <cstring>
#include <iostream>

#include "capture/atomic_file.hpp"
#include "capture/clock.hpp"
#include "io/error.hpp"

namespace hisc::capture {

namespace {
constexpr int64_t kCheckNs = 1000000000;     // data rate, for the time left
constexpr int64_t kManifestNs = 2000000000;  // manifest rewrite while recording

std::string disk_full_message(long long free, long long limit, const std::string& dir) {
  return "disk full: " + std::to_string(free) + " bytes free on " + dir + ", below min_free_bytes " +
         std::to_string(limit);
}
}  // namespace

LogWriter::LogWriter(WriterConfig config, TotalsFn totals)
    : config_(std::move(config)), totals_(std::move(totals)), thread_([this] { run(); }) {}

LogWriter::~LogWriter() {
  stop("shutdown");
  quit_ = true;
  queue_cv_.notify_all();
  thread_.join();
}

std::string LogWriter::start(MetadataPtr metadata) {
  std::lock_guard<std::mutex> lock(session_mutex_);
  if (session_) return "";
  std::error_code ec;
  std::filesystem::create_directories(config_.output_dir, ec);
  const long long free = free_bytes(config_.output_dir);
  if (free >= 0 && free < config_.min_free_bytes) {
    const std::string why = disk_full_message(free, config_.min_free_bytes, config_.output_dir);
    std::lock_guard<std::mutex> s(status_mutex_);
    status_.message = why;
    return why;
  }
  const int64_t mono = mono_now_ns();
  try {
    session_ = std::make_unique<LogSession>(config_.output_dir, real_now_ns(), mono, config_.limits,
                                            std::move(metadata), config_.stream_names.size());
  } catch (const Error& e) {
    std::lock_guard<std::mutex> s(status_mutex_);
    status_.message = e.what();
    return e.what();
  }
  baseline_ = totals_();
  start_mono_ns_ = last_sync_ns_ = last_check_ns_ = last_manifest_ns_ = mono;
  bytes_at_check_ = 0;
  remaining_s_ = -1;
  free_bytes_ = free;
  {
    std::lock_guard<std::mutex> q(queue_mutex_);
    generation_.fetch_add(1, std::memory_order_acq_rel);
    recording_ = true;
  }
  try {
    write_manifest(*session_, manifest_json(*session_, config_.rig, session_totals(), {}));
  } catch (const Error& e) {
    std::cerr << "hisc-capture: " << e.what() << std::endl;
  }
  {
    std::lock_guard<std::mutex> s(status_mutex_);
    status_.message.clear();
    status_.stop_reason.clear();
  }
  update_status();
  std::cerr << "hisc-capture: recording " << session_->dir() << std::endl;
  return "";
}

void LogWriter::stop(const std::string& reason, const std::string& message) {
  std::lock_guard<std::mutex> lock(session_mutex_);
  if (session_) finish(reason, message);
}

Push LogWriter::push(Event&& event) {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  if (!recording_) return Push::not_recording;
  const int64_t size = int64_t(event.data->size());
  if (queued_bytes_ + size > config_.queue_bytes) return Push::full;
  queued_bytes_ += size;
  queue_.push_back(std::move(event));
  queue_cv_.notify_one();
  return Push::queued;
}

void LogWriter::set_metadata(MetadataPtr metadata) {
  std::lock_guard<std::mutex> lock(session_mutex_);
  if (!session_) return;
  try {
    session_->set_metadata(std::move(metadata), mono_now_ns());
  } catch (const Error& e) {
    finish("write_error", e.what());
  }
}

WriterStatus LogWriter::status() const {
  std::lock_guard<std::mutex> lock(status_mutex_);
  return status_;
}

void LogWriter::run() {
  std::deque<Event> batch;
  while (!quit_) {
    {
      std::unique_lock<std::mutex> q(queue_mutex_);
      queue_cv_.wait_for(q, std::chrono::milliseconds(50), [this] { return !queue_.empty() || quit_; });
    }
    std::lock_guard<std::mutex> lock(session_mutex_);
    {
      std::lock_guard<std::mutex> q(queue_mutex_);
      batch.swap(queue_);
      queued_bytes_ = 0;
    }
    const int64_t mono = mono_now_ns();
    if (!session_) {
      batch.clear();
      continue;
    }
    write_batch(batch, mono);
    if (session_) periodic(mono);
  }
}

void LogWriter::write_batch(std::deque<Event>& batch, int64_t mono_ns) {
  try {
    for (const Event& e : batch) session_->write(e, mono_ns);
    batch.clear();
  } catch (const Error& e) {
    batch.clear();
    const long long free = free_bytes(config_.output_dir);
    const bool full = free >= 0 && free < std::max<long long>(config_.min_free_bytes, 1 << 20);
    finish(full ? "disk_full" : "write_error", std::string(full ? "disk full: " : "") + e.what());
  }
}

void LogWriter::periodic(int64_t mono_ns) {
  try {
    if (mono_ns - last_sync_ns_ >= config_.flush_ns) {
      session_->sync();
      last_sync_ns_ = mono_ns;
    }
  } catch (const Error& e) {
    finish("write_error", e.what());
    return;
  }
  // Free space after every batch (a statvfs is a microsecond), so that the limit is seen before the disk fills.
  free_bytes_ = free_bytes(session_->dir());
  if (free_bytes_ >= 0 && free_bytes_ < config_.min_free_bytes) {
    finish("disk_full", disk_full_message(free_bytes_, config_.min_free_bytes, session_->dir()));
    return;
  }
  if (mono_ns - last_check_ns_ >= kCheckNs) {
    const int64_t bytes = session_->bytes();
    const double rate = double(bytes - bytes_at_check_) * 1e9 / double(mono_ns - last_check_ns_);
    remaining_s_ = rate > 0 && free_bytes_ >= 0 ? double(free_bytes_ - config_.min_free_bytes) / rate : -1;
    bytes_at_check_ = bytes;
    last_check_ns_ = mono_ns;
  }
  if (mono_ns - last_manifest_ns_ >= kManifestNs) {
    last_manifest_ns_ = mono_ns;
    try {
      write_manifest(*session_, manifest_json(*session_, config_.rig, session_totals(), {}));
    } catch (const Error& e) {
      std::cerr << "hisc-capture: " << e.what() << std::endl;
    }
  }
  update_status();
}

void LogWriter::finish(const std::string& reason, const std::string& message) {
  std::deque<Event> rest;
  {
    std::lock_guard<std::mutex> q(queue_mutex_);
    recording_ = false;
    rest.swap(queue_);
    queued_bytes_ = 0;
  }
  std::string why = message;
  const bool failed = reason == "write_error" || reason == "disk_full";
  try {
    if (!failed)
      for (const Event& e : rest) session_->write(e, mono_now_ns());
    if (failed)
      session_->abandon();
    else
      session_->close();
  } catch (const Error& e) {
    if (why.empty()) why = e.what();
    session_->abandon();
  }
  ManifestStop stop{real_now_ns(), reason, why};
  try {
    write_manifest(*session_, manifest_json(*session_, config_.rig, session_totals(), stop));
  } catch (const Error& e) {
    std::cerr << "hisc-capture: " << e.what() << std::endl;
  }
  std::cerr << "hisc-capture: recording stopped (" << reason << ")" << (why.empty() ? "" : ": " + why) << ": "
            << session_->dir() << std::endl;
  {
    std::lock_guard<std::mutex> s(status_mutex_);
    status_.stop_reason = reason;
    status_.message = why;
  }
  session_.reset();
  update_status();
}

std::vector<StreamTotals> LogWriter::session_totals() const {
  std::vector<StreamTotals> now = totals_();
  for (size_t i = 0; i < now.size(); ++i) {
    if (i < baseline_.size()) {
      now[i].gaps -= baseline_[i].gaps;
      now[i].drops -= baseline_[i].drops;
    }
    now[i].count = i < session_->logged().size() ? session_->logged()[i] : 0;
  }
  return now;
}

void LogWriter::update_status() {
  std::lock_guard<std::mutex> s(status_mutex_);
  status_.recording = session_ != nullptr;
  if (session_) {
    status_.session = session_->name();
    status_.session_dir = session_->dir();
    status_.log_file = session_->current_file();
    status_.log_bytes = session_->bytes();
    status_.start_mono_ns = start_mono_ns_;
    status_.free_bytes = free_bytes_;
    status_.remaining_s = remaining_s_;
  } else {
    status_.session.clear();
    status_.log_file.clear();
    status_.remaining_s = -1;
    status_.free_bytes = free_bytes(config_.output_dir);
  }
}

}  // namespace hisc::capture
