#pragma once
// CRC-64/XZ (ECMA-182, reflected), the checksum at the end of Ouster firmware 3.x packets.
#include <cstddef>
#include <cstdint>

#include "ouster/profile.hpp"

namespace hisc::ouster {

uint64_t crc64(const uint8_t* data, size_t size);

// Firmware 3+ with the STANDARD header fills the last 8 footer bytes of non-LEGACY packets with a CRC;
// FUSA headers and older firmware leave zeros or a placeholder there.
bool stream_carries_crc(int firmware_major, HeaderType header, bool legacy_profile);

// The CRC over all bytes but the last 8 equals the little-endian value stored in them, or that value
// is one of the placeholders (0, 0xDEADBEEF0000C0DE) that firmware 2.x and pre-release 3.x write.
bool packet_crc_ok(const uint8_t* packet, size_t size);

}  // namespace hisc::ouster
