#include "mocap/pns_encode.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include "io/error.hpp"

namespace hisc::mocap {

namespace {

template <typename T>
void put(std::vector<uint8_t>& out, size_t offset, T v) {
  std::memcpy(out.data() + offset, &v, sizeof(T));  // little-endian hosts, as the receivers expect
}

}  // namespace

std::vector<uint8_t> encode_pns_binary(const PnsPacket& p) {
  const PnsHeader& h = p.header;
  const std::string what = "PN binary frame of '" + h.avatar_name + "'";
  if (h.form == PnsForm::text) throw Error(what + ": the text form is encoded with encode_pns_text");
  const bool legacy = h.form == PnsForm::binary_legacy;
  if (h.version.legacy() != legacy)
    throw Error(what + ": data version " + std::to_string(h.version.major) + "." + std::to_string(h.version.minor) +
                " selects the " + (legacy ? "current" : "older") + " header layout");
  if (h.avatar_name.size() > 32) throw Error(what + ": the name has more than 32 bytes");
  if (p.values.empty() || p.values.size() > kPnsMaxDataCount)
    throw Error(what + ": " + std::to_string(p.values.size()) + " values, not 1 to " +
                std::to_string(kPnsMaxDataCount));
  if (!legacy && (h.frame_index < 0 || h.frame_index > int64_t(0xFFFFFFFF)))
    throw Error(what + ": frame index " + std::to_string(h.frame_index) + " does not fit the header's u32");

  std::vector<uint8_t> out(kPnsHeaderSize + 4 * p.values.size(), 0);
  put<uint16_t>(out, 0, kPnsStartToken);
  out[2] = h.version.build;
  out[3] = h.version.revision;
  out[4] = h.version.minor;
  out[5] = h.version.major;
  const uint8_t disp = h.with_displacement.value_or(false), ref = h.with_reference.value_or(false);
  if (legacy) {
    put<uint32_t>(out, 6, uint32_t(p.values.size()));
    put<uint32_t>(out, 10, disp);
    put<uint32_t>(out, 14, ref);
    put<uint32_t>(out, 18, h.avatar_index);
    std::memcpy(out.data() + 22, h.avatar_name.data(), h.avatar_name.size());
  } else {
    put<uint16_t>(out, 6, uint16_t(p.values.size()));
    out[8] = disp;
    out[9] = ref;
    put<uint32_t>(out, 10, h.avatar_index);
    std::memcpy(out.data() + 14, h.avatar_name.data(), h.avatar_name.size());
    put<uint32_t>(out, 46, uint32_t(h.frame_index));
  }
  put<uint16_t>(out, 62, kPnsEndToken);
  std::memcpy(out.data() + kPnsHeaderSize, p.values.data(), 4 * p.values.size());
  return out;
}

std::vector<std::vector<uint8_t>> split_pns_datagram(const std::vector<uint8_t>& d, size_t first_size) {
  if (first_size < kPnsHeaderSize)
    throw Error("PN datagram split: the first part must hold the 64-byte header, not " + std::to_string(first_size));
  std::vector<std::vector<uint8_t>> out;
  for (size_t at = 0; at < d.size() || out.empty(); at += first_size) {
    const size_t n = std::min(first_size, d.size() - at);
    out.emplace_back(d.begin() + long(at), d.begin() + long(at + n));
    if (n == 0) break;
  }
  return out;
}

}  // namespace hisc::mocap
