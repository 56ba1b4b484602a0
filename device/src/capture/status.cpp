#include "capture/status.hpp"

#include <hiscmsg/capture_status_t.hpp>

namespace hisc::capture {

using Json = nlohmann::json;

Json status_json(const StatusReport& r) {
  Json streams = Json::array();
  for (const auto& s : r.streams)
    streams.push_back({{"name", s.name},
                       {"rate_hz", s.rate_hz},
                       {"count", s.count},
                       {"bytes", s.bytes},
                       {"gaps", s.gaps},
                       {"drops", s.drops},
                       {"rejected", s.rejected},
                       {"last_mono_ns", s.last_mono_ns},
                       {"alive", s.alive}});
  return {{"recording", r.writer.recording},
          {"session", r.writer.session},
          {"session_dir", r.writer.session_dir},
          {"elapsed_s", r.elapsed_s},
          {"free_bytes", r.writer.free_bytes},
          {"remaining_s", r.writer.remaining_s},
          {"log_file", r.writer.log_file},
          {"log_bytes", r.writer.log_bytes},
          {"streams", streams},
          {"message", r.message},
          {"stop_reason", r.writer.stop_reason},
          {"sync_events", r.sync_events},
          {"odometry", r.odometry},
          {"metadata", r.metadata_source.empty() ? Json(nullptr) : Json(r.metadata_source)}};
}

SharedBytes encode_status(const StatusReport& r, const Stamp& stamp) {
  hiscmsg::capture_status_t m;
  m.host_mono_ns = stamp.host_mono_ns;
  m.host_real_ns = stamp.host_real_ns;
  m.recording = r.writer.recording;
  m.session = r.writer.session;
  m.elapsed_s = r.elapsed_s;
  m.free_bytes = r.writer.free_bytes;
  m.remaining_s = r.writer.remaining_s;
  m.log_file = r.writer.log_file;
  m.log_bytes = r.writer.log_bytes;
  m.num_streams = int32_t(r.streams.size());
  for (const auto& s : r.streams) {
    m.stream_name.push_back(s.name);
    m.stream_rate_hz.push_back(s.rate_hz);
    m.stream_count.push_back(s.count);
    m.stream_gaps.push_back(s.gaps);
    m.stream_drops.push_back(s.drops);
    m.stream_last_mono_ns.push_back(s.last_mono_ns);
    m.stream_alive.push_back(s.alive);
  }
  m.message = r.message;
  return encode_message(m);
}

}  // namespace hisc::capture
