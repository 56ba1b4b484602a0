#pragma once
// IPv4 fragment reassembly: tcpdump stores a 24 KB Ouster datagram as ~17 fragments.
#include <cstdint>
#include <map>
#include <optional>
#include <tuple>
#include <vector>

#include "io/datagram.hpp"

namespace hisc::io {

struct Ipv4Fragment {
  uint32_t src = 0, dst = 0;
  uint16_t id = 0;
  uint8_t protocol = 0;
  uint32_t offset = 0;       // bytes into the original payload
  bool more_fragments = false;
  const uint8_t* data = nullptr;
  size_t size = 0;
  int64_t time_ns = 0;       // capture time
};

struct ReassemblyStats {
  uint64_t reassembled = 0;
  uint64_t expired = 0;      // datagrams whose fragments never all arrived
  uint64_t overlapping = 0;  // fragments that contradicted earlier ones
};

class Ipv4Reassembler {
 public:
  // A datagram whose fragments span more than `timeout_ns` of capture time is given up: a stale fragment
  // with a reused IP id must not be glued to a new datagram.
  explicit Ipv4Reassembler(size_t max_pending = 64, int64_t timeout_ns = 2'000'000'000)
      : max_pending_(max_pending), timeout_ns_(timeout_ns) {}
  // Adds one fragment; returns the whole IP payload once every byte has arrived.
  std::optional<Bytes> add(const Ipv4Fragment& fragment);
  // Everything still pending is lost: counts it as expired.
  void flush();
  const ReassemblyStats& stats() const { return stats_; }

 private:
  using Key = std::tuple<uint32_t, uint32_t, uint16_t, uint8_t>;
  struct Pending {
    std::map<uint32_t, Bytes> pieces;  // offset -> bytes
    std::optional<uint32_t> total;     // known once the last fragment arrived
    uint64_t order = 0;
    int64_t last_time_ns = 0;
  };
  size_t max_pending_;
  int64_t timeout_ns_;
  uint64_t counter_ = 0;
  std::map<Key, Pending> pending_;
  ReassemblyStats stats_;
};

}  // namespace hisc::io
