#pragma once
// Events of an LCM event log (the device's capture format), with a clear error where a log is damaged.
#include <cstdint>
#include <memory>
#include <string>

#include "io/datagram.hpp"

namespace lcm {
class LogFile;
}

namespace hisc::io {

struct LcmEvent {
  int64_t timestamp_us = 0;  // the logger's receive time
  std::string channel;
  Bytes data;
};

// True when the file starts with the LCM event sync word 0xEDA1DA01 (big-endian).
bool is_lcm_log(const std::string& path);

class LcmLogReader {
 public:
  explicit LcmLogReader(const std::string& path);
  ~LcmLogReader();
  LcmLogReader(const LcmLogReader&) = delete;
  LcmLogReader& operator=(const LcmLogReader&) = delete;

  // Next event; false at the end. Throws hisc::Error on a damaged or truncated tail,
  // after every whole event before it was returned.
  bool next(LcmEvent& out);
  uint64_t events_read() const { return events_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::unique_ptr<lcm::LogFile> log_;
  long size_ = 0;
  long last_end_ = 0;  // file offset just after the last whole event
  uint64_t events_ = 0;
};

}  // namespace hisc::io
