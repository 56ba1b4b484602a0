#include "mocap/pns_assembler.hpp"

namespace hisc::mocap {

PnsResult PnsAssembler::reject(PnsReject r) {
  ++rejects_[size_t(r)];
  return {PnsStatus::rejected, r};
}

PnsResult PnsAssembler::complete(const PnsHeader& h, const uint8_t* data) {
  frame_.header = h;
  read_pns_values(h, data, frame_.values);
  ++frames_;
  return {PnsStatus::frame, PnsReject::ok};
}

void PnsAssembler::flush() {
  if (open_.empty()) return;
  open_.clear();
  ++rejects_[size_t(PnsReject::incomplete)];
}

PnsResult PnsAssembler::add(const uint8_t* data, size_t size) {
  if (!open_.empty() && !has_pns_header(data, size)) {
    const size_t want = pns_frame_size(open_header_);
    if (open_.size() + size > want) {
      open_.clear();
      return reject(PnsReject::oversized);
    }
    open_.insert(open_.end(), data, data + size);
    if (open_.size() < want) return {PnsStatus::pending, PnsReject::ok};
    const PnsResult r = complete(open_header_, open_.data());
    open_.clear();
    return r;
  }
  flush();  // a new header ends an unfinished frame
  if (size >= 2 && data[0] == 0xFF && data[1] == 0xDD) {
    PnsHeader h;
    const PnsReject r = read_pns_header(data, size, h);
    if (r != PnsReject::ok) return reject(r);
    const size_t want = pns_frame_size(h);
    if (size > want) return reject(PnsReject::oversized);
    if (size == want) return complete(h, data);
    open_.assign(data, data + size);
    open_header_ = h;
    return {PnsStatus::pending, PnsReject::ok};
  }
  const PnsReject r = parse_pns_datagram(data, size, frame_);
  if (r != PnsReject::ok) return reject(r);
  ++frames_;
  return {PnsStatus::frame, PnsReject::ok};
}

}  // namespace hisc::mocap
