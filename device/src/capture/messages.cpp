#include "capture/messages.hpp"

#include <hiscmsg/mocap_datagram_t.hpp>
#include <hiscmsg/raw_packet_t.hpp>
#include <hiscmsg/sensor_metadata_t.hpp>

#include <cstring>

namespace hisc::capture {

namespace {

// LCM's wire format written straight into one buffer: the datagram is copied once, not into a message first and
// then again into its encoding (a third of the receiving thread's work at the OS1-128's rate). The generated
// decoders read it back in the tests.
class Encoder {
 public:
  explicit Encoder(size_t size) : out_(std::make_shared<Bytes>(size)) {}
  Encoder& i64(int64_t v) { return be(uint64_t(v), 8); }
  Encoder& i32(int32_t v) { return be(uint32_t(v), 4); }
  Encoder& text(const std::string& s) {
    i32(int32_t(s.size() + 1));
    bytes(reinterpret_cast<const uint8_t*>(s.data()), s.size());
    (*out_)[at_++] = 0;
    return *this;
  }
  Encoder& bytes(const uint8_t* data, size_t size) {
    if (size) std::memcpy(out_->data() + at_, data, size);
    at_ += size;
    return *this;
  }
  SharedBytes done() { return out_; }

 private:
  Encoder& be(uint64_t v, int n) {
    for (int i = n - 1; i >= 0; --i, v >>= 8) (*out_)[at_ + size_t(i)] = uint8_t(v & 0xFF);
    at_ += size_t(n);
    return *this;
  }
  std::shared_ptr<Bytes> out_;
  size_t at_ = 0;
};

size_t text_size(const std::string& s) { return 4 + s.size() + 1; }

}  // namespace

SharedBytes encode_raw_packet(const Stamp& stamp, int64_t seq, int port, const std::string& source,
                              const uint8_t* data, size_t size) {
  Encoder e(8 + 8 + 8 + 8 + 4 + text_size(source) + 4 + size);
  return e.i64(hiscmsg::raw_packet_t::getHash())
      .i64(stamp.host_mono_ns)
      .i64(stamp.host_real_ns)
      .i64(seq)
      .i32(port)
      .text(source)
      .i32(int32_t(size))
      .bytes(data, size)
      .done();
}

SharedBytes encode_mocap(const Stamp& stamp, int64_t seq, int port, const std::string& source,
                         const MocapHeaderFields& header, const uint8_t* data, size_t size) {
  Encoder e(8 + 8 + 8 + 8 + 4 + text_size(source) + 4 + text_size(header.avatar_name) + 8 + 4 + size);
  return e.i64(hiscmsg::mocap_datagram_t::getHash())
      .i64(stamp.host_mono_ns)
      .i64(stamp.host_real_ns)
      .i64(seq)
      .i32(port)
      .text(source)
      .i32(header.avatar_index)
      .text(header.avatar_name)
      .i64(header.frame_index)
      .i32(int32_t(size))
      .bytes(data, size)
      .done();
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
