// Metadata JSON of any shape: parsed or refused with hisc::Error, never a crash or another exception.
#include <cstddef>
#include <cstdint>
#include <string>

#include "io/error.hpp"
#include "ouster/metadata.hpp"
#include "ouster/packet_format.hpp"
#include "ouster/xyz_lut.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto info = hisc::ouster::parse_metadata(text, "fuzz.json");
    hisc::ouster::make_packet_format(info);
    // Fuzzed sizes could ask for gigabytes: build the table only for sensor-sized frames.
    if (size_t(info.format.columns_per_frame) * size_t(info.format.pixels_per_column) <= 4096 * 128)
      hisc::ouster::make_xyz_lut(info);
  } catch (const hisc::Error&) {
  }
  return 0;
}
