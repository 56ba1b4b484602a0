#pragma once
// Why a datagram on a sensor stream is not used. Each reason is counted; none is fatal.
#include <array>
#include <cstddef>
#include <cstdint>

#include "ouster/metadata.hpp"
#include "ouster/packet_format.hpp"

namespace hisc::ouster {

enum class Reject { ok, truncated, oversized, wrong_packet_type, wrong_init_id, wrong_serial, bad_crc };
constexpr size_t kRejectReasons = 7;
using RejectCounts = std::array<uint64_t, kRejectReasons>;  // indexed by Reject

const char* name(Reject reason);

// What a packet of one stream must be: its size, its header (if any) and whether it carries a CRC.
struct PacketExpectation {
  size_t size = 0;
  bool has_header = false;
  HeaderType header = HeaderType::STANDARD;
  uint16_t packet_type = 0;
  bool crc = false;
};

// Size, packet type, init_id and serial (each only when both sides are non-zero), then the CRC.
Reject check_packet(const PacketExpectation& expect, const SensorInfo& info, const uint8_t* data, size_t size);

}  // namespace hisc::ouster
