#pragma once
// The lidar and IMU datagrams of a pcap (fragments reassembled), told apart by their destination port.
#include <memory>
#include <string>

#include "io/pcap_reader.hpp"
#include "replay/outgoing.hpp"

namespace hisc::replay {

class PcapSource : public Source {
 public:
  PcapSource(std::string path, uint16_t lidar_port, uint16_t imu_port);
  bool next(Outgoing& out) override;
  void rewind() override;
  uint64_t skipped() const { return skipped_; }  // datagrams to other ports

 private:
  std::string path_;
  uint16_t lidar_port_, imu_port_;
  std::unique_ptr<io::PcapReader> reader_;
  io::Datagram datagram_;
  int64_t first_ns_ = -1;
  uint64_t skipped_ = 0;
};

}  // namespace hisc::replay
