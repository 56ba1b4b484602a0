#pragma once
// A UDP payload with the addressing a decoder needs, from a socket, a pcap or an LCM log.
#include <cstdint>
#include <vector>

namespace hisc::io {

using Bytes = std::vector<uint8_t>;

struct Datagram {
  int64_t time_ns = 0;     // capture or receive time on the host clock
  uint16_t src_port = 0;
  uint16_t dst_port = 0;
  Bytes payload;
};

}  // namespace hisc::io
