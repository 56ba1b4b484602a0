#include "replay/log_source.hpp"

#include <hiscmsg/mocap_datagram_t.hpp>
#include <hiscmsg/raw_packet_t.hpp>
#include <utility>

#include "io/error.hpp"

namespace hisc::replay {

namespace {

template <typename Message>
Message decode(const io::LcmEvent& e, const std::string& path, uint64_t event_number) {
  Message m;
  if (m.decode(e.data.data(), 0, int(e.data.size())) < 0)
    throw file_error(path, "event " + std::to_string(event_number) + " on " + e.channel + " does not decode");
  return m;
}

}  // namespace

LogSource::LogSource(std::string path) : path_(std::move(path)) { rewind(); }

void LogSource::rewind() {
  reader_ = std::make_unique<io::LcmLogReader>(path_);
  first_ns_ = -1;
  skipped_ = 0;
}

bool LogSource::next(Outgoing& out) {
  while (reader_->next(event_)) {
    int64_t mono_ns;
    if (event_.channel == "OUSTER_LIDAR" || event_.channel == "OUSTER_IMU") {
      auto m = decode<hiscmsg::raw_packet_t>(event_, path_, reader_->events_read());
      mono_ns = m.host_mono_ns;
      out.stream = event_.channel == "OUSTER_LIDAR" ? Stream::lidar : Stream::imu;
      out.payload = std::move(m.data);
    } else if (event_.channel == "MOCAP") {
      auto m = decode<hiscmsg::mocap_datagram_t>(event_, path_, reader_->events_read());
      mono_ns = m.host_mono_ns;
      out.stream = Stream::mocap;
      out.payload = std::move(m.data);
    } else {
      ++skipped_;
      continue;
    }
    if (first_ns_ < 0) first_ns_ = mono_ns;
    out.time_ns = mono_ns - first_ns_;
    return true;
  }
  return false;
}

}  // namespace hisc::replay
