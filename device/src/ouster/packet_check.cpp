#include "ouster/packet_check.hpp"

#include "ouster/crc64.hpp"

namespace hisc::ouster {

const char* name(Reject reason) {
  switch (reason) {
    case Reject::ok: return "ok";
    case Reject::truncated: return "truncated";
    case Reject::oversized: return "oversized";
    case Reject::wrong_packet_type: return "wrong_packet_type";
    case Reject::wrong_init_id: return "wrong_init_id";
    case Reject::wrong_serial: return "wrong_serial";
    case Reject::bad_crc: return "bad_crc";
  }
  return "?";
}

Reject check_packet(const PacketExpectation& e, const SensorInfo& info, const uint8_t* data, size_t size) {
  if (size < e.size) return Reject::truncated;
  if (size > e.size) return Reject::oversized;
  if (!e.has_header) return Reject::ok;
  if (header_packet_type(e.header, data) != e.packet_type) return Reject::wrong_packet_type;
  const uint32_t init_id = header_init_id(e.header, data);
  if (init_id != 0 && info.init_id != 0 && init_id != info.init_id) return Reject::wrong_init_id;
  const uint64_t serial = header_serial(e.header, data);
  if (serial != 0 && info.serial != 0 && serial != info.serial) return Reject::wrong_serial;
  if (e.crc && !packet_crc_ok(data, size)) return Reject::bad_crc;
  return Reject::ok;
}

}  // namespace hisc::ouster
