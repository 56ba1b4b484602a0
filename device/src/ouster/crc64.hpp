#pragma once
// CRC-64/XZ (ECMA-182, reflected), the checksum at the end of Ouster firmware 3.x packets.
#include <cstddef>
#include <cstdint>

namespace hisc::ouster {

uint64_t crc64(const uint8_t* data, size_t size);

}  // namespace hisc::ouster
