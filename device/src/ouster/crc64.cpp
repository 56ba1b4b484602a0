#include "ouster/crc64.hpp"

#include <lzma.h>

namespace hisc::ouster {

// liblzma's crc64 is exactly the ECMA-182 reflected CRC with all-ones init and final xor.
uint64_t crc64(const uint8_t* data, size_t size) { return lzma_crc64(data, size, 0); }

}  // namespace hisc::ouster
