#include "io/pcap_reader.hpp"

#include <pcap/pcap.h>

#include "io/bytes.hpp"
#include "io/error.hpp"

namespace hisc::io {

namespace {
constexpr int kLinkNull = DLT_NULL, kLinkEthernet = DLT_EN10MB, kLinkRaw = DLT_RAW, kLinkSll = DLT_LINUX_SLL;
constexpr int kLinkIpv4 = 228, kLinkIpv6 = 229, kLinkSll2 = 276;
constexpr uint8_t kProtoUdp = 17;
}  // namespace

PcapReader::PcapReader(const std::string& path) : path_(path) {
  char err[PCAP_ERRBUF_SIZE] = {0};
  handle_ = pcap_open_offline_with_tstamp_precision(path.c_str(), PCAP_TSTAMP_PRECISION_NANO, err);
  if (!handle_) throw file_error(path, std::string("not a readable pcap file: ") + err);
  linktype_ = pcap_datalink(handle_);
}

PcapReader::~PcapReader() {
  if (handle_) pcap_close(handle_);
}

PcapStats PcapReader::stats() const {
  PcapStats s = stats_;
  s.fragments = reassembler_.stats();
  return s;
}

bool PcapReader::next(Datagram& out) {
  for (;;) {
    pcap_pkthdr* header = nullptr;
    const u_char* data = nullptr;
    const int rc = pcap_next_ex(handle_, &header, &data);
    if (rc == PCAP_ERROR_BREAK) {
      reassembler_.flush();
      return false;
    }
    if (rc < 0) throw file_error(path_, std::string("damaged after record ") + std::to_string(stats_.records) +
                                            ": " + pcap_geterr(handle_));
    ++stats_.records;
    const int64_t t = int64_t(header->ts.tv_sec) * 1000000000LL + int64_t(header->ts.tv_usec);
    if (parse_record(data, header->caplen, t, out)) return true;
  }
}

bool PcapReader::parse_record(const uint8_t* d, size_t n, int64_t t, Datagram& out) {
  switch (linktype_) {
    case kLinkEthernet: {
      size_t off = 12;
      uint16_t type = n >= 14 ? read_be16(d + 12) : 0;
      while ((type == 0x8100 || type == 0x88a8) && n >= off + 6) {  // VLAN tags
        off += 4;
        type = read_be16(d + off);
      }
      off += 2;
      if ((type == 0x0800 || type == 0x86dd) && n > off) return parse_ip(d + off, n - off, t, out);
      break;
    }
    case kLinkSll:
      if (n > 16) return parse_ip(d + 16, n - 16, t, out);
      break;
    case kLinkSll2:
      if (n > 20) return parse_ip(d + 20, n - 20, t, out);
      break;
    case kLinkNull:
      if (n > 4) return parse_ip(d + 4, n - 4, t, out);
      break;
    case kLinkRaw:
    case kLinkIpv4:
    case kLinkIpv6:
      return parse_ip(d, n, t, out);
    default:
      break;
  }
  ++stats_.skipped;
  return false;
}

bool PcapReader::parse_ip(const uint8_t* d, size_t n, int64_t t, Datagram& out) {
  if (n < 1) return ++stats_.skipped, false;
  const int version = d[0] >> 4;
  if (version == 6) {
    // Fixed header only: Ouster sends UDP straight after it.
    if (n < 40 || d[6] != kProtoUdp) return ++stats_.skipped, false;
    const size_t len = std::min<size_t>(read_be16(d + 4), n - 40);
    return emit_udp(d + 40, len, t, out);
  }
  if (version != 4 || n < 20) return ++stats_.skipped, false;
  const size_t ihl = size_t(d[0] & 0x0f) * 4;
  const size_t total = read_be16(d + 2);
  if (ihl < 20 || total < ihl || n < ihl || d[9] != kProtoUdp) return ++stats_.skipped, false;
  const size_t len = std::min(total, n) - ihl;
  const uint16_t flags_offset = read_be16(d + 6);
  const bool more = flags_offset & 0x2000;
  const uint32_t offset = uint32_t(flags_offset & 0x1fff) * 8;
  if (!more && offset == 0) return emit_udp(d + ihl, len, t, out);

  Ipv4Fragment f;
  f.src = read_be32(d + 12);
  f.dst = read_be32(d + 16);
  f.id = read_be16(d + 4);
  f.protocol = d[9];
  f.offset = offset;
  f.more_fragments = more;
  f.data = d + ihl;
  f.size = len;
  f.time_ns = t;
  auto whole = reassembler_.add(f);
  if (!whole) return false;
  return emit_udp(whole->data(), whole->size(), t, out);
}

bool PcapReader::emit_udp(const uint8_t* d, size_t n, int64_t t, Datagram& out) {
  if (n < 8) return ++stats_.skipped, false;
  const size_t udp_len = read_be16(d + 4);
  if (udp_len < 8 || udp_len > n) return ++stats_.skipped, false;
  out.time_ns = t;
  out.src_port = read_be16(d);
  out.dst_port = read_be16(d + 2);
  out.payload.assign(d + 8, d + udp_len);
  ++stats_.udp_datagrams;
  return true;
}

}  // namespace hisc::io
