#include "replay/bvh_source.hpp"

#include <cmath>
#include <utility>

#include "io/error.hpp"
#include "mocap/pns_encode.hpp"

namespace hisc::replay {

BvhSource::BvhSource(const std::string& path, uint32_t avatar_index, std::string avatar_name)
    : motion_(read_bvh(path)), avatar_index_(avatar_index), avatar_name_(std::move(avatar_name)) {
  if (motion_.channels == 0 || motion_.channels > mocap::kPnsMaxDataCount)
    throw file_error(path, std::to_string(motion_.channels) + " channels a frame; a PN Studio frame carries 1 to " +
                               std::to_string(mocap::kPnsMaxDataCount));
  if (avatar_name_.size() > 32) throw file_error(path, "performer name '" + avatar_name_ + "' has more than 32 bytes");
}

bool BvhSource::next(Outgoing& out) {
  if (next_frame_ >= motion_.frames) return false;
  const size_t k = next_frame_++;
  mocap::PnsPacket p;
  p.header.form = mocap::PnsForm::binary;
  p.header.avatar_index = avatar_index_;
  p.header.avatar_name = avatar_name_;
  p.header.frame_index = int64_t(k % (size_t(1) << 32));
  p.header.with_displacement = motion_.with_displacement();
  p.header.with_reference = false;
  p.values.assign(motion_.frame(k), motion_.frame(k) + motion_.channels);
  out.time_ns = std::llround(double(k) * motion_.frame_time_s * 1e9);
  out.stream = Stream::mocap;
  out.payload = mocap::encode_pns_binary(p);
  return true;
}

}  // namespace hisc::replay
