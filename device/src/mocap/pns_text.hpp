#pragma once
// The string form of the BVH broadcast: "<avatar index> <avatar name> v0 v1 ... ||". The grammar, the number
// spellings it accepts and how they round to float32 are in docs/pnstudio.md; the Python decoder follows the same.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "mocap/pns_datagram.hpp"

namespace hisc::mocap {

// After any leading ASCII whitespace the datagram begins with a digit (the avatar index).
bool looks_like_pns_text(const uint8_t* data, size_t size);

// One text record; the header has form text, no flags, no frame index.
PnsReject parse_pns_text(const uint8_t* data, size_t size, PnsPacket& out);

// One number token of the grammar as float32 (decimal -> nearest double -> nearest float32), or nullopt.
std::optional<float> parse_pns_number(const char* begin, const char* end);

// The text record Axis Studio sends: values with 6 decimals ("%f"), separated by one space, then " ||".
// Throws hisc::Error for a name that the form cannot carry (empty, longer than 32 bytes, whitespace, NUL, "||")
// or a value count outside 1..kPnsMaxDataCount.
std::string encode_pns_text(uint32_t avatar_index, const std::string& avatar_name, const float* values, size_t count);

}  // namespace hisc::mocap
