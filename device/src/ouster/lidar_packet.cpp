#include "ouster/lidar_packet.hpp"

#include "io/bytes.hpp"

namespace hisc::ouster {

using io::read_le;

Reject validate_lidar_packet(const PacketFormat& f, const SensorInfo& info, const uint8_t* data, size_t size) {
  PacketExpectation e;
  e.size = f.lidar_packet_size;
  e.has_header = f.lidar_has_header();
  e.header = f.header;
  e.packet_type = kPacketTypeLidar;
  e.crc = f.lidar_crc;
  return check_packet(e, info, data, size);
}

LidarColumn lidar_column(const PacketFormat& f, const uint8_t* packet, int index) {
  const uint8_t* c = packet + f.layout.packet_header + size_t(index) * f.column_size;
  LidarColumn col;
  col.timestamp = read_le<uint64_t>(c + kColumnTimestamp);
  col.measurement_id = read_le<uint16_t>(c + kColumnMeasurementId);
  col.status = f.lidar_has_header() ? read_le<uint16_t>(c + kColumnStatus) : read_le<uint32_t>(c + f.column_size - 4);
  col.pixels = c + f.layout.column_header;
  return col;
}

int packet_slot(const PacketFormat& f, const uint8_t* packet) {
  return lidar_column(f, packet, 0).measurement_id / f.columns_per_packet;
}

}  // namespace hisc::ouster
