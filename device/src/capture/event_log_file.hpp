#pragma once
// One file in LCM's event-log format (lcm eventlog.c), written by hand so that the daemon decides when data reaches
// the disk: each event is sync word 0xEDA1DA01, event number (i64), timestamp in us (i64), channel length (i32),
// data length (i32), the channel (no NUL) and the data, all big-endian. A crash leaves at most a cut last event,
// which readers treat as the end.
#include <cstdint>
#include <cstdio>
#include <string>

#include "capture/messages.hpp"

namespace hisc::capture {

class EventLogFile {
 public:
  // Creates the file; never opens an existing one (O_EXCL). Throws hisc::Error naming it.
  explicit EventLogFile(const std::string& path);
  ~EventLogFile();
  EventLogFile(const EventLogFile&) = delete;
  EventLogFile& operator=(const EventLogFile&) = delete;

  // Throws hisc::Error (with errno's text, e.g. "No space left on device") when the write fails.
  void write(const std::string& channel, int64_t timestamp_us, const uint8_t* data, size_t size);
  // Hands buffered bytes to the kernel and waits until they are on the disk.
  void sync();
  void close();  // sync, then close; throws like write
  // After a failed write (a full disk): closes without caring for errors and cuts the file back to what the last
  // sync made durable, whole events only, which also frees room for the manifest.
  void abandon();

  const std::string& path() const { return path_; }
  int64_t bytes() const { return bytes_; }
  int64_t events() const { return events_; }
  int64_t synced_bytes() const { return synced_bytes_; }
  int64_t synced_events() const { return synced_events_; }
  int last_errno() const { return last_errno_; }  // errno of the last failure, e.g. ENOSPC
  static size_t event_size(size_t channel_size, size_t data_size) { return 28 + channel_size + data_size; }

 private:
  [[noreturn]] void fail(const std::string& what);
  std::string path_;
  std::FILE* file_ = nullptr;
  int64_t bytes_ = 0;
  int64_t events_ = 0;
  int last_errno_ = 0;
  int64_t synced_bytes_ = 0, synced_events_ = 0;
};

}  // namespace hisc::capture
