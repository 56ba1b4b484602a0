#include "capture/mocap_attribution.hpp"

#include "io/error.hpp"
#include "mocap/pns_datagram.hpp"

namespace hisc::capture {

namespace {
constexpr size_t kMaxSenders = 64;  // garbage from many ports must not grow the table without bound
}

MocapForms mocap_forms_from_name(const std::string& name) {
  if (name == "auto") return MocapForms::any;
  if (name == "binary") return MocapForms::binary;
  if (name == "string") return MocapForms::text;
  throw Error("pnstudio form \"" + name + "\" is not auto, binary or string");
}

MocapAttribution MocapAttributor::classify(const sockaddr_in& from, const uint8_t* data, size_t size) {
  const uint64_t sender = uint64_t(from.sin_addr.s_addr) << 16 | from.sin_port;
  MocapAttribution out;
  mocap::PnsHeader h;
  const bool binary = mocap::has_pns_header(data, size);
  const bool readable = mocap::read_pns_header(data, size, h) == mocap::PnsReject::ok;
  const bool wanted = h.form == mocap::PnsForm::text ? forms_ != MocapForms::binary : forms_ != MocapForms::text;
  if (readable && wanted) {
    out.header.avatar_index = int32_t(h.avatar_index);
    out.header.avatar_name = h.avatar_name;
    out.header.frame_index = h.frame_index;
    open_.erase(sender);
    const int64_t rest = int64_t(mocap::pns_frame_size(h)) - int64_t(size);
    if (binary && rest > 0) {
      if (open_.size() >= kMaxSenders) open_.clear();
      open_[sender] = {out.header, rest};
    }
    return out;
  }
  auto it = open_.find(sender);
  if (!binary && it != open_.end()) {
    out.header = it->second.header;
    out.continuation = true;
    it->second.remaining -= int64_t(size);
    if (it->second.remaining <= 0) open_.erase(it);
    return out;
  }
  if (it != open_.end()) open_.erase(it);
  return out;
}

}  // namespace hisc::capture
