#pragma once
// Lidar packets: validation and the columns they carry.
#include <cstddef>
#include <cstdint>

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

}  // namespace hisc::ouster
