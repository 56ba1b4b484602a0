#pragma once
// Decoding helpers shared by the Ouster tests.
#include <string>
#include <vector>

#include "io/pcap_reader.hpp"
#include "ouster/decoder.hpp"
#include "ouster/packet_source.hpp"
#include "shared_data.hpp"

namespace hisc::test {

struct DecodedAll {
  ouster::SensorInfo info;
  std::vector<ouster::LidarFrame> frames;
  std::vector<ouster::ImuSample> imu;
  ouster::DecodeStats stats;
};

inline DecodedAll decode_file(const std::string& input, const std::string& meta = "") {
  ouster::PacketSource source(input, meta);
  ouster::Decoded d;
  while (source.next(d)) {
  }
  return {source.info(), std::move(d.frames), std::move(d.imu), source.stats()};
}

inline std::vector<io::Datagram> read_datagrams(const std::string& pcap) {
  io::PcapReader reader(pcap);
  std::vector<io::Datagram> out;
  io::Datagram d;
  while (reader.next(d)) out.push_back(d);
  return out;
}

inline DecodedAll decode_datagrams(const ouster::SensorInfo& info, const std::vector<io::Datagram>& datagrams) {
  ouster::Decoder decoder(info);
  ouster::Decoded d;
  for (const auto& g : datagrams) decoder.add(g, std::nullopt, d);
  decoder.finish(d);
  return {info, std::move(d.frames), std::move(d.imu), decoder.stats()};
}

inline int valid_columns(const ouster::LidarFrame& f) {
  int n = 0;
  for (uint32_t s : f.status) n += s & 1;
  return n;
}

inline uint64_t sum(const std::vector<uint32_t>& v) {
  uint64_t s = 0;
  for (uint32_t x : v) s += x;
  return s;
}

inline uint64_t sum(const std::vector<uint64_t>& v) {
  uint64_t s = 0;
  for (uint64_t x : v) s += x;  // wraps mod 2^64, like numpy's uint64 sum
  return s;
}

}  // namespace hisc::test
