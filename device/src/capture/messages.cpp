#include "capture/messages.hpp"

#include <hiscmsg/mocap_datagram_t.hpp>
#include <hiscmsg/raw_packet_t.hpp>
#include <hiscmsg/sensor_metadata_t.hpp>

namespace hisc::capture {

SharedBytes encode_raw_packet(const Stamp& stamp, int64_t seq, int port, const std::string& source,
                              const uint8_t* data, size_t size) {
  hiscmsg::raw_packet_t m;
  m.host_mono_ns = stamp.host_mono_ns;
  m.host_real_ns = stamp.host_real_ns;
  m.seq = seq;
  m.port = port;
  m.source = source;
  m.nbytes = int32_t(size);
  m.data.assign(data, data + size);
  return encode_message(m);
}

SharedBytes encode_mocap(const Stamp& stamp, int64_t seq, int port, const std::string& source,
                         const MocapHeaderFields& header, const uint8_t* data, size_t size) {
  hiscmsg::mocap_datagram_t m;
  m.host_mono_ns = stamp.host_mono_ns;
  m.host_real_ns = stamp.host_real_ns;
  m.seq = seq;
  m.port = port;
  m.source = source;
  m.avatar_index = header.avatar_index;
  m.avatar_name = header.avatar_name;
  m.frame_index = header.frame_index;
  m.nbytes = int32_t(size);
  m.data.assign(data, data + size);
  return encode_message(m);
}

SharedBytes encode_metadata(const Stamp& stamp, const std::string& sensor, const std::string& serial,
                            int64_t init_id, const std::string& json) {
  hiscmsg::sensor_metadata_t m;
  m.host_mono_ns = stamp.host_mono_ns;
  m.host_real_ns = stamp.host_real_ns;
  m.sensor = sensor;
  m.serial = serial;
  m.init_id = init_id;
  m.json = json;
  return encode_message(m);
}

}  // namespace hisc::capture
