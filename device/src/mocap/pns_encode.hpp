#pragma once
// Binary BVH broadcast datagrams as Axis Studio sends them, for the simulated rig and the replay tool.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "mocap/pns_datagram.hpp"

namespace hisc::mocap {

// One whole binary frame: header.form picks the layout (binary or binary_legacy), header.version is written as
// given, data_count is values.size(); flags left unknown are written 0. Reserved fields are 0.
// Throws hisc::Error for what the layout cannot carry: a version that selects the other layout, a name over 32
// bytes, a value count outside 1..kPnsMaxDataCount, a current-layout frame_index outside 0..2^32-1, the text form.
std::vector<uint8_t> encode_pns_binary(const PnsPacket& packet);

// A datagram cut as a host that splits frames sends it: the first `first_size` bytes (header and the first floats),
// then continuations of at most first_size bytes each. One piece when it fits. first_size must be at least 64.
std::vector<std::vector<uint8_t>> split_pns_datagram(const std::vector<uint8_t>& datagram,
                                                     size_t first_size = kPnsSplitFirstSize);

}  // namespace hisc::mocap
