#include "io/lcm_log_reader.hpp"

#include <cstdio>
#include <fstream>
#include <lcm/lcm-cpp.hpp>

#include "io/bytes.hpp"
#include "io/error.hpp"

namespace hisc::io {

namespace {
constexpr uint32_t kLcmSyncWord = 0xEDA1DA01;
}  // namespace

bool is_lcm_log(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  uint8_t magic[4] = {0, 0, 0, 0};
  return f.read(reinterpret_cast<char*>(magic), 4) && read_be32(magic) == kLcmSyncWord;
}

LcmLogReader::LcmLogReader(const std::string& path) : path_(path) {
  log_ = std::make_unique<lcm::LogFile>(path, "r");
  if (!log_->good()) throw file_error(path, "cannot be opened as an LCM log");
  std::FILE* f = log_->getFilePtr();
  std::fseek(f, 0, SEEK_END);
  size_ = std::ftell(f);
  std::fseek(f, 0, SEEK_SET);
}

LcmLogReader::~LcmLogReader() = default;

bool LcmLogReader::next(LcmEvent& out) {
  const lcm::LogEvent* e = log_->readNextEvent();
  if (!e) {
    // liblcm reports a cut or garbled event like the end of the file: what is left over tells them apart.
    if (last_end_ < size_)
      throw file_error(path_, "truncated or damaged after event " + std::to_string(events_) + " (byte " +
                                  std::to_string(last_end_) + " of " + std::to_string(size_) +
                                  "); the events before it were read");
    return false;
  }
  ++events_;
  last_end_ = std::ftell(log_->getFilePtr());
  out.timestamp_us = e->timestamp;
  out.channel = e->channel;
  const auto* data = static_cast<const uint8_t*>(e->data);
  out.data.assign(data, data + e->datalen);
  return true;
}

}  // namespace hisc::io
