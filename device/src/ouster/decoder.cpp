#include "ouster/decoder.hpp"

#include "ouster/lidar_packet.hpp"

namespace hisc::ouster {

Decoder::Decoder(SensorInfo info)
    : info_(std::move(info)), format_(make_packet_format(info_)), assembler_(format_) {}

std::optional<Stream> Decoder::classify(const io::Datagram& d) const {
  const bool lidar_on = format_.lidar_packet_size > 0, imu_on = format_.imu_packet_size > 0;
  const bool lidar_port = info_.udp_port_lidar && d.dst_port == *info_.udp_port_lidar;
  const bool imu_port = info_.udp_port_imu && d.dst_port == *info_.udp_port_imu;
  const size_t size = d.payload.size();
  if (lidar_port && imu_port) {  // one port for both: the IMU size tells them apart
    if (imu_on && size == format_.imu_packet_size) return Stream::imu;
    if (lidar_on) return Stream::lidar;
    return imu_on ? std::optional(Stream::imu) : std::nullopt;
  }
  if (lidar_port) return lidar_on ? std::optional(Stream::lidar) : std::nullopt;
  if (imu_port) return imu_on ? std::optional(Stream::imu) : std::nullopt;
  // Metadata without a port (legacy files): a datagram of the stream's exact size belongs to it.
  if (!info_.udp_port_lidar && lidar_on && size == format_.lidar_packet_size) return Stream::lidar;
  if (!info_.udp_port_imu && imu_on && size == format_.imu_packet_size) return Stream::imu;
  return std::nullopt;
}

void Decoder::add(const io::Datagram& d, std::optional<Stream> stream, Decoded& out) {
  std::optional<Stream> s = stream ? stream : classify(d);
  if ((s == Stream::lidar && format_.lidar_packet_size == 0) || (s == Stream::imu && format_.imu_packet_size == 0))
    s.reset();  // a log channel of a stream the metadata turns off
  const uint8_t* data = d.payload.data();
  const size_t size = d.payload.size();
  if (!s) {
    ++stats_.other_port;
  } else if (*s == Stream::lidar) {
    const Reject r = validate_lidar_packet(format_, info_, data, size);
    if (r != Reject::ok) return void(++stats_.lidar_rejects[size_t(r)]);
    ++stats_.lidar_packets;
    assembler_.add(data, out.frames);
  } else {
    const Reject r = validate_imu_packet(format_, info_, data, size);
    if (r != Reject::ok) return void(++stats_.imu_rejects[size_t(r)]);
    ++stats_.imu_packets;
    parse_imu_samples(format_, data, out.imu);
  }
}

void Decoder::finish(Decoded& out) { assembler_.finish(out.frames); }

DecodeStats Decoder::stats() const {
  DecodeStats s = stats_;
  s.frames = assembler_.stats();
  return s;
}

}  // namespace hisc::ouster
