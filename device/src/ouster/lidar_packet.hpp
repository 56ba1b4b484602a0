#pragma once
// Lidar packets: validation and the columns they carry.
#include <cstddef>
#include <cstdint>

#include "io/bytes.hpp"
#include "ouster/packet_check.hpp"
#include "ouster/packet_format.hpp"

namespace hisc::ouster {

Reject validate_lidar_packet(const PacketFormat& format, const SensorInfo& info, const uint8_t* data, size_t size);

struct LidarColumn {
  uint64_t timestamp = 0;  // ns, sensor clock
  uint16_t measurement_id = 0;
  uint32_t status = 0;     // raw: 0/1 for current profiles, 0xFFFFFFFF for valid LEGACY columns
  const uint8_t* pixels = nullptr;
  bool valid() const { return status & 1; }
};

// Column `index` (0 .. columns_per_packet-1) of a validated packet.
LidarColumn lidar_column(const PacketFormat& format, const uint8_t* packet, int index);

// The packet's place in its frame: measurement_id of its first column / columns_per_packet.
int packet_slot(const PacketFormat& format, const uint8_t* packet);

inline uint32_t pixel_field(const PacketFormat& format, const FieldSpec& field, const LidarColumn& column, int row) {
  return uint32_t(read_field(field, column.pixels + size_t(row) * size_t(format.layout.pixel_size)));
}

// One field of every pixel of a column, written to out[row * out_stride]: the decoder's hot loop, so the
// field is read with one fixed-width load per pixel (every range field fits in 4 bytes from its offset).
inline void column_field(const PacketFormat& format, const FieldSpec& field, const LidarColumn& column,
                         uint32_t* out, size_t out_stride) {
  const size_t stride = size_t(format.layout.pixel_size);
  const uint8_t* p = column.pixels + field.offset;
  const int rows = format.pixels_per_column;
  if (field.bytes > 4 || size_t(field.offset) + 4 > stride) {
    for (int r = 0; r < rows; ++r) out[size_t(r) * out_stride] = pixel_field(format, field, column, r);
    return;
  }
  const uint32_t mask = uint32_t(field.mask);
  if (field.shift >= 0) {
    for (int r = 0; r < rows; ++r) out[size_t(r) * out_stride] = (io::read_le<uint32_t>(p + size_t(r) * stride) & mask) >> field.shift;
  } else {
    for (int r = 0; r < rows; ++r) out[size_t(r) * out_stride] = (io::read_le<uint32_t>(p + size_t(r) * stride) & mask) << -field.shift;
  }
}

}  // namespace hisc::ouster
