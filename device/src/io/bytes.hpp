#pragma once
// Unaligned little- and big-endian reads: packet fields sit at arbitrary offsets.
#include <cstdint>
#include <cstring>

namespace hisc::io {

template <typename T>
inline T read_le(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));  // x86 and ARM hosts are little-endian, as the sensors are
  return v;
}
inline uint16_t read_be16(const uint8_t* p) { return uint16_t(p[0] << 8 | p[1]); }
inline uint32_t read_be32(const uint8_t* p) {
  return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3];
}

}  // namespace hisc::io
