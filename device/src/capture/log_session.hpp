#pragma once
// One recording: a new folder OUTPUT/YYYYmmdd-HHMMSS, files capture-0000.lcm, capture-0001.lcm, ... rotated by size
// and age, each opening with the sensor metadata and repeating it, and the manifest beside them.
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "capture/event_log_file.hpp"
#include "capture/sensor_metadata.hpp"

namespace hisc::capture {

struct SessionLimits {
  int64_t rotate_bytes = 2000000000;
  int64_t rotate_ns = 300000000000;
  int64_t metadata_repeat_ns = 10000000000;
};

struct FileRecord {
  std::string name;
  int64_t bytes = 0, events = 0;
};

// Session name for a realtime instant: YYYYmmdd-HHMMSS, UTC.
std::string session_name(int64_t real_ns);

class LogSession {
 public:
  // Creates OUTPUT/NAME (NAME-2, NAME-3, ... if a folder of that name exists) and its first file.
  LogSession(const std::string& output_dir, int64_t real_ns, int64_t mono_ns, const SessionLimits& limits,
             MetadataPtr metadata, size_t num_streams);

  // Writes one event, rotating first when the file is full or old, and repeating the metadata when due.
  void write(const Event& event, int64_t mono_ns);
  // New metadata (e.g. the sensor came back): written at once and at the start of every later file.
  void set_metadata(MetadataPtr metadata, int64_t mono_ns);
  void sync() {
    file_->sync();
    synced_logged_ = logged_;
  }
  void close();
  void abandon();  // after a failed write: the current file cut back to its last sync (EventLogFile::abandon)

  const std::string& name() const { return name_; }
  const std::string& dir() const { return dir_; }
  std::string current_file() const { return file_ ? file_->path() : ""; }
  int64_t bytes() const;  // all files so far
  std::vector<FileRecord> files() const;
  const std::vector<int64_t>& logged() const { return logged_; }  // events per stream
  const MetadataPtr& metadata() const { return metadata_; }
  int64_t start_real_ns() const { return start_real_ns_; }

 private:
  void open_next(int64_t mono_ns);
  void write_metadata(int64_t mono_ns);

  std::string dir_, name_;
  SessionLimits limits_;
  MetadataPtr metadata_;
  std::unique_ptr<EventLogFile> file_;
  int64_t file_opened_mono_ns_ = 0, metadata_written_mono_ns_ = 0;
  std::vector<FileRecord> closed_;
  std::vector<int64_t> logged_;
  std::vector<int64_t> synced_logged_;  // logged_ as of the last sync, what abandon() keeps
  int64_t start_real_ns_ = 0;
};

}  // namespace hisc::capture
