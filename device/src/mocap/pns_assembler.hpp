#pragma once
// Frames of one sender out of its datagrams, joining frames that the host split over several: a datagram that
// begins with a whole header opens a frame of 64 + 4 * data_count bytes; while one is open, any other datagram is
// its continuation (bytes appended as they come). Each datagram's result is counted; nothing here throws.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "mocap/pns_datagram.hpp"

namespace hisc::mocap {

enum class PnsStatus { frame, pending, rejected };

struct PnsResult {
  PnsStatus status = PnsStatus::rejected;
  PnsReject reason = PnsReject::ok;  // why, when rejected
};

// One per sender (address:port): continuations carry no avatar, so they belong to the last first part from the
// same sender. Two performers on one port come from one sender one frame after the other.
class PnsAssembler {
 public:
  // One datagram. On PnsStatus::frame, frame() holds the completed frame until the next call.
  PnsResult add(const uint8_t* data, size_t size);
  const PnsPacket& frame() const { return frame_; }

  bool pending() const { return !open_.empty(); }
  // Gives up an open frame (counted incomplete), e.g. when the sender has been silent too long.
  void flush();

  const PnsRejectCounts& rejects() const { return rejects_; }
  uint64_t frames() const { return frames_; }

 private:
  PnsResult reject(PnsReject r);
  PnsResult complete(const PnsHeader& h, const uint8_t* data);

  std::vector<uint8_t> open_;  // the bytes so far of a split frame
  PnsHeader open_header_;
  PnsPacket frame_;
  PnsRejectCounts rejects_{};
  uint64_t frames_ = 0;
};

}  // namespace hisc::mocap
