#include "mocap/pns_datagram.hpp"

#include <cstring>

#include "io/bytes.hpp"
#include "mocap/pns_text.hpp"

namespace hisc::mocap {

namespace {

using io::read_le;

// Current header (NeuronDataReader b15+ DataType.h, Axis Neuron 3.8, Axis Studio).
constexpr size_t kVersion = 2, kCount = 6, kDisp = 8, kRef = 9, kIndex = 10, kName = 14, kFrame = 46;
// Older header (NeuronDataReader beta 11 / PNLib BvhOutputBinaryHeader): u32 count, u32 BOOL flags.
constexpr size_t kLegacyCount = 6, kLegacyDisp = 10, kLegacyRef = 14, kLegacyIndex = 18, kLegacyName = 22;
constexpr size_t kEnd = 62, kNameSize = 32;

std::string avatar_name(const uint8_t* p) {
  const void* nul = std::memchr(p, 0, kNameSize);
  const size_t n = nul ? size_t(static_cast<const uint8_t*>(nul) - p) : kNameSize;
  return std::string(reinterpret_cast<const char*>(p), n);
}

// 0 or 1, or nullopt for anything else.
template <typename T>
std::optional<bool> flag(const uint8_t* p) {
  const T v = read_le<T>(p);
  if (v > 1) return std::nullopt;
  return v == 1;
}

PnsReject read_binary_header(const uint8_t* d, size_t size, PnsHeader& h) {
  if (size < kPnsHeaderSize) return PnsReject::truncated;
  if (read_le<uint16_t>(d + kEnd) != kPnsEndToken) return PnsReject::bad_token;
  h = PnsHeader{};
  h.version = {d[kVersion + 3], d[kVersion + 2], d[kVersion + 1], d[kVersion]};
  std::optional<bool> disp, ref;
  if (h.version.legacy()) {
    h.form = PnsForm::binary_legacy;
    h.data_count = read_le<uint32_t>(d + kLegacyCount);
    disp = flag<uint32_t>(d + kLegacyDisp);
    ref = flag<uint32_t>(d + kLegacyRef);
    h.avatar_index = read_le<uint32_t>(d + kLegacyIndex);
    h.avatar_name = avatar_name(d + kLegacyName);
  } else {
    h.form = PnsForm::binary;
    h.data_count = read_le<uint16_t>(d + kCount);
    disp = flag<uint8_t>(d + kDisp);
    ref = flag<uint8_t>(d + kRef);
    h.avatar_index = read_le<uint32_t>(d + kIndex);
    h.avatar_name = avatar_name(d + kName);
    h.frame_index = read_le<uint32_t>(d + kFrame);
  }
  if (!disp || !ref) return PnsReject::bad_flags;
  h.with_displacement = disp;
  h.with_reference = ref;
  if (h.data_count == 0 || h.data_count > kPnsMaxDataCount) return PnsReject::bad_count;
  return PnsReject::ok;
}

bool starts_with_token(const uint8_t* d, size_t size) { return size >= 2 && read_le<uint16_t>(d) == kPnsStartToken; }

}  // namespace

const char* name(PnsReject reason) {
  switch (reason) {
    case PnsReject::ok: return "ok";
    case PnsReject::truncated: return "truncated";
    case PnsReject::oversized: return "oversized";
    case PnsReject::bad_token: return "bad_token";
    case PnsReject::bad_flags: return "bad_flags";
    case PnsReject::bad_count: return "bad_count";
    case PnsReject::bad_text: return "bad_text";
    case PnsReject::incomplete: return "incomplete";
  }
  return "?";
}

const char* name(PnsForm form) {
  switch (form) {
    case PnsForm::binary: return "binary";
    case PnsForm::binary_legacy: return "binary_legacy";
    case PnsForm::text: return "text";
  }
  return "?";
}

bool has_pns_header(const uint8_t* data, size_t size) {
  return size >= kPnsHeaderSize && starts_with_token(data, size) && read_le<uint16_t>(data + kEnd) == kPnsEndToken;
}

PnsReject read_pns_header(const uint8_t* data, size_t size, PnsHeader& out) {
  if (size < 2) return PnsReject::truncated;
  if (starts_with_token(data, size)) return read_binary_header(data, size, out);
  if (looks_like_pns_text(data, size)) {
    PnsPacket p;
    const PnsReject r = parse_pns_text(data, size, p);
    if (r == PnsReject::ok) out = p.header;
    return r;
  }
  return PnsReject::bad_token;
}

void read_pns_values(const PnsHeader& h, const uint8_t* data, std::vector<float>& out) {
  out.resize(h.data_count);
  std::memcpy(out.data(), data + kPnsHeaderSize, 4 * size_t(h.data_count));  // little-endian hosts, as the senders
}

PnsReject parse_pns_datagram(const uint8_t* data, size_t size, PnsPacket& out) {
  if (size < 2) return PnsReject::truncated;
  if (!starts_with_token(data, size)) {
    if (looks_like_pns_text(data, size)) return parse_pns_text(data, size, out);
    return PnsReject::bad_token;
  }
  PnsHeader h;
  const PnsReject r = read_binary_header(data, size, h);
  if (r != PnsReject::ok) return r;
  if (size < pns_frame_size(h)) return PnsReject::truncated;
  if (size > pns_frame_size(h)) return PnsReject::oversized;
  out.header = h;
  read_pns_values(h, data, out.values);
  return PnsReject::ok;
}

}  // namespace hisc::mocap
