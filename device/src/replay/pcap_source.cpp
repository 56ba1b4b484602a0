#include "replay/pcap_source.hpp"

#include <utility>

namespace hisc::replay {

PcapSource::PcapSource(std::string path, uint16_t lidar_port, uint16_t imu_port)
    : path_(std::move(path)), lidar_port_(lidar_port), imu_port_(imu_port) {
  rewind();
}

void PcapSource::rewind() {
  reader_ = std::make_unique<io::PcapReader>(path_);
  first_ns_ = -1;
  skipped_ = 0;
}

bool PcapSource::next(Outgoing& out) {
  while (reader_->next(datagram_)) {
    if (datagram_.dst_port != lidar_port_ && datagram_.dst_port != imu_port_) {
      ++skipped_;
      continue;
    }
    if (first_ns_ < 0) first_ns_ = datagram_.time_ns;
    out.time_ns = datagram_.time_ns - first_ns_;
    out.stream = datagram_.dst_port == lidar_port_ ? Stream::lidar : Stream::imu;
    out.payload.swap(datagram_.payload);
    return true;
  }
  return false;
}

}  // namespace hisc::replay
