#include "capture/log_session.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>

#include "capture/clock.hpp"
#include "io/error.hpp"

namespace hisc::capture {

namespace fs = std::filesystem;

std::string session_name(int64_t real_ns) {
  const time_t t = time_t(real_ns / 1000000000);
  tm utc;
  gmtime_r(&t, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y%m%d-%H%M%S", &utc);
  return text;
}

LogSession::LogSession(const std::string& output_dir, int64_t real_ns, int64_t mono_ns, const SessionLimits& limits,
                       MetadataPtr metadata, size_t num_streams)
    : limits_(limits),
      metadata_(std::move(metadata)),
      logged_(num_streams, 0),
      synced_logged_(num_streams, 0),
      start_real_ns_(real_ns) {
  std::error_code ec;
  fs::create_directories(output_dir, ec);
  if (ec) throw file_error(output_dir, "cannot be created: " + ec.message());
  const std::string base = session_name(real_ns);
  for (int n = 1;; ++n) {
    name_ = n == 1 ? base : base + "-" + std::to_string(n);
    dir_ = (fs::path(output_dir) / name_).string();
    if (mkdir(dir_.c_str(), 0755) == 0) break;  // mkdir, not create_directories: an existing folder is never reused
    if (errno != EEXIST) throw file_error(dir_, std::string("cannot be created: ") + std::strerror(errno));
  }
  open_next(mono_ns);
}

void LogSession::open_next(int64_t mono_ns) {
  if (file_) {
    file_->close();
    synced_logged_ = logged_;
    closed_.push_back({fs::path(file_->path()).filename().string(), file_->bytes(), file_->events()});
  }
  char name[32];
  std::snprintf(name, sizeof name, "capture-%04zu.lcm", closed_.size());
  file_ = std::make_unique<EventLogFile>((fs::path(dir_) / name).string());
  file_opened_mono_ns_ = mono_ns;
  write_metadata(mono_ns);
}

void LogSession::write_metadata(int64_t mono_ns) {
  metadata_written_mono_ns_ = mono_ns;
  if (!metadata_) return;
  const int64_t real_ns = real_now_ns();
  const auto data = encode_metadata({mono_ns, real_ns}, "ouster", metadata_->serial, metadata_->init_id,
                                    metadata_->json_text);
  file_->write(kChannelMetadata, real_ns / 1000, data->data(), data->size());
}

void LogSession::write(const Event& event, int64_t mono_ns) {
  const size_t size = EventLogFile::event_size(std::strlen(event.channel), event.data->size());
  const bool has_data = file_->events() > (metadata_ ? 1 : 0);
  if (has_data && (file_->bytes() + int64_t(size) > limits_.rotate_bytes ||
                   mono_ns - file_opened_mono_ns_ >= limits_.rotate_ns))
    open_next(mono_ns);
  else if (mono_ns - metadata_written_mono_ns_ >= limits_.metadata_repeat_ns)
    write_metadata(mono_ns);
  file_->write(event.channel, event.timestamp_us, event.data->data(), event.data->size());
  if (event.stream >= 0 && size_t(event.stream) < logged_.size()) ++logged_[size_t(event.stream)];
}

void LogSession::set_metadata(MetadataPtr metadata, int64_t mono_ns) {
  metadata_ = std::move(metadata);
  write_metadata(mono_ns);
}

void LogSession::close() {
  if (!file_) return;
  file_->close();
  closed_.push_back({fs::path(file_->path()).filename().string(), file_->bytes(), file_->events()});
  file_.reset();
}

void LogSession::abandon() {
  if (!file_) return;
  file_->abandon();
  logged_ = synced_logged_;
  closed_.push_back({fs::path(file_->path()).filename().string(), file_->bytes(), file_->events()});
  file_.reset();
}

int64_t LogSession::bytes() const {
  int64_t total = file_ ? file_->bytes() : 0;
  for (const auto& f : closed_) total += f.bytes;
  return total;
}

std::vector<FileRecord> LogSession::files() const {
  auto out = closed_;
  if (file_) out.push_back({fs::path(file_->path()).filename().string(), file_->bytes(), file_->events()});
  return out;
}

}  // namespace hisc::capture
