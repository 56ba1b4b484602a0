#pragma once
// PN Studio / Axis Studio BVH broadcast datagrams: the 64-byte binary header in its current and its older layout,
// and the string form. Layouts, sources and rules: docs/pnstudio.md. Bad datagrams are counted, never fatal.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace hisc::mocap {

constexpr size_t kPnsHeaderSize = 64;
constexpr uint16_t kPnsStartToken = 0xDDFF;  // bytes FF DD
constexpr uint16_t kPnsEndToken = 0xEEFF;    // at offset 62
constexpr uint32_t kPnsMaxDataCount = 4096;  // floats; a 59-joint frame with everything is 360
constexpr size_t kPnsSplitFirstSize = 1472;  // what fits one 1500-byte Ethernet frame

enum class PnsReject { ok, truncated, oversized, bad_token, bad_flags, bad_count, bad_text, incomplete };
constexpr size_t kPnsRejectReasons = 8;
using PnsRejectCounts = std::array<uint64_t, kPnsRejectReasons>;  // indexed by PnsReject
const char* name(PnsReject reason);

// binary: the current header (u16 count, u8 flags, frame index); binary_legacy: data version 1.0.x.x (u32 count,
// u32 BOOL flags, no frame index); text: "<avatar index> <avatar name> v0 v1 ... ||".
enum class PnsForm { binary, binary_legacy, text };
const char* name(PnsForm form);

struct PnsVersion {
  uint8_t major = 1, minor = 1, revision = 0, build = 0;
  bool legacy() const { return major == 1 && minor == 0; }  // selects the older layout
  bool operator==(const PnsVersion& o) const {
    return major == o.major && minor == o.minor && revision == o.revision && build == o.build;
  }
};

struct PnsHeader {
  PnsForm form = PnsForm::binary;
  PnsVersion version;                      // binary forms only
  uint32_t data_count = 0;                 // float32 values of the frame
  std::optional<bool> with_displacement;   // unknown (nullopt) in the text form
  std::optional<bool> with_reference;
  uint32_t avatar_index = 0;
  std::string avatar_name;                 // the bytes before the first NUL, at most 32
  int64_t frame_index = -1;                // -1: the form has none (older header, text)
};

struct PnsPacket {
  PnsHeader header;
  std::vector<float> values;  // data_count of them
};

// Bytes a binary frame of this header takes: header + 4 * data_count.
inline size_t pns_frame_size(const PnsHeader& h) { return kPnsHeaderSize + 4 * size_t(h.data_count); }

// True when the datagram begins with a whole binary header: both tokens in place (a new frame, not a continuation).
bool has_pns_header(const uint8_t* data, size_t size);

// The header of a binary datagram (a whole frame or the first part of a split one) or of a text datagram, for the
// logger. Checks tokens, flags and count, not the size beyond the header.
PnsReject read_pns_header(const uint8_t* data, size_t size, PnsHeader& out);

// A datagram that holds one whole frame: binary (size must be exactly header + 4 * count) or text.
PnsReject parse_pns_datagram(const uint8_t* data, size_t size, PnsPacket& out);

// The floats of a whole binary frame whose header `h` was read from `data` (size == pns_frame_size(h)).
void read_pns_values(const PnsHeader& h, const uint8_t* data, std::vector<float>& out);

}  // namespace hisc::mocap
