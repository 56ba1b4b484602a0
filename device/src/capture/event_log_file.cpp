#include "capture/event_log_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "io/error.hpp"

namespace hisc::capture {

namespace {

constexpr uint32_t kSyncWord = 0xEDA1DA01;

void put_be(uint8_t* p, uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i, v >>= 8) p[i] = uint8_t(v & 0xFF);
}

}  // namespace

EventLogFile::EventLogFile(const std::string& path) : path_(path) {
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) fail("cannot be created");
  file_ = fdopen(fd, "wb");
  if (!file_) {
    ::close(fd);
    fail("cannot be opened");
  }
  std::setvbuf(file_, nullptr, _IOFBF, 1 << 20);
}

EventLogFile::~EventLogFile() {
  if (file_) std::fclose(file_);
}

void EventLogFile::fail(const std::string& what) {
  last_errno_ = errno;
  throw file_error(path_, what + ": " + std::strerror(last_errno_));
}

void EventLogFile::write(const std::string& channel, int64_t timestamp_us, const uint8_t* data, size_t size) {
  uint8_t header[28];
  put_be(header, kSyncWord, 4);
  put_be(header + 4, uint64_t(events_), 8);
  put_be(header + 12, uint64_t(timestamp_us), 8);
  put_be(header + 20, channel.size(), 4);
  put_be(header + 24, size, 4);
  if (std::fwrite(header, 1, sizeof header, file_) != sizeof header ||
      std::fwrite(channel.data(), 1, channel.size(), file_) != channel.size() ||
      (size && std::fwrite(data, 1, size, file_) != size))
    fail("write failed");
  bytes_ += int64_t(event_size(channel.size(), size));
  ++events_;
}

void EventLogFile::sync() {
  if (std::fflush(file_) != 0) fail("write failed");
  if (fdatasync(fileno(file_)) != 0) fail("sync failed");
  synced_bytes_ = bytes_;
  synced_events_ = events_;
}

void EventLogFile::abandon() {
  if (!file_) return;
  std::fclose(file_);
  file_ = nullptr;
  if (::truncate(path_.c_str(), off_t(synced_bytes_)) == 0) {
    const int fd = open(path_.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd >= 0) {
      fdatasync(fd);
      ::close(fd);
    }
  }
  bytes_ = synced_bytes_;
  events_ = synced_events_;
}

void EventLogFile::close() {
  if (!file_) return;
  sync();
  std::FILE* f = file_;
  file_ = nullptr;
  if (std::fclose(f) != 0) fail("close failed");
}

}  // namespace hisc::capture
