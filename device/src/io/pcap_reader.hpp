#pragma once
// UDP datagrams from a pcap or pcapng file (libpcap), IPv4 fragments reassembled.
#include <memory>
#include <string>

#include "io/datagram.hpp"
#include "io/ip_reassembly.hpp"

typedef struct pcap pcap_t;

namespace hisc::io {

struct PcapStats {
  uint64_t records = 0;
  uint64_t udp_datagrams = 0;
  uint64_t skipped = 0;  // not IPv4/IPv6 UDP, or malformed headers
  ReassemblyStats fragments;
};

class PcapReader {
 public:
  explicit PcapReader(const std::string& path);
  ~PcapReader();
  PcapReader(const PcapReader&) = delete;
  PcapReader& operator=(const PcapReader&) = delete;

  // Next whole UDP datagram; false at the end. Throws hisc::Error on a damaged file,
  // after every datagram before the damage was returned.
  bool next(Datagram& out);
  PcapStats stats() const;
  const std::string& path() const { return path_; }

 private:
  bool parse_record(const uint8_t* data, size_t size, int64_t time_ns, Datagram& out);
  bool parse_ip(const uint8_t* data, size_t size, int64_t time_ns, Datagram& out);
  bool emit_udp(const uint8_t* data, size_t size, int64_t time_ns, Datagram& out);

  std::string path_;
  pcap_t* handle_ = nullptr;
  int linktype_ = 0;
  Ipv4Reassembler reassembler_;
  PcapStats stats_;
};

}  // namespace hisc::io
