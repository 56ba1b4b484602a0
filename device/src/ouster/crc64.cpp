#include "ouster/crc64.hpp"

#include <lzma.h>

#include "io/bytes.hpp"

namespace hisc::ouster {

namespace {
constexpr uint64_t kPlaceholder = 0xDEADBEEF0000C0DEull;
}  // namespace

// liblzma's crc64 is exactly the ECMA-182 reflected CRC with all-ones init and final xor.
uint64_t crc64(const uint8_t* data, size_t size) { return lzma_crc64(data, size, 0); }

bool stream_carries_crc(int firmware_major, HeaderType header, bool legacy_profile) {
  return firmware_major >= 3 && header == HeaderType::STANDARD && !legacy_profile;
}

bool packet_crc_ok(const uint8_t* packet, size_t size) {
  if (size < 8) return false;
  const uint64_t stored = io::read_le<uint64_t>(packet + size - 8);
  return stored == 0 || stored == kPlaceholder || stored == crc64(packet, size - 8);
}

}  // namespace hisc::ouster
