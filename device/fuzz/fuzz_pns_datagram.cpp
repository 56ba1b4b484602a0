// PN Studio datagrams of any bytes: decoded or counted as rejected, never a crash or an exception; what decodes
// encodes again to a datagram that decodes the same.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "mocap/pns_assembler.hpp"
#include "mocap/pns_encode.hpp"
#include "mocap/pns_text.hpp"

using namespace hisc::mocap;

namespace {

void require(bool ok) {
  if (!ok) std::abort();
}

bool same(const PnsPacket& a, const PnsPacket& b) {
  return a.header.avatar_index == b.header.avatar_index && a.header.avatar_name == b.header.avatar_name &&
         a.header.data_count == b.header.data_count && a.values.size() == b.values.size();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  PnsPacket p;
  const PnsReject r = parse_pns_datagram(data, size, p);
  PnsHeader h;
  read_pns_header(data, size, h);
  if (r == PnsReject::ok) {
    require(p.values.size() == p.header.data_count);
    PnsPacket q;
    if (p.header.form == PnsForm::text) {
      const std::string t = encode_pns_text(p.header.avatar_index, p.header.avatar_name, p.values.data(),
                                            p.values.size());
      require(parse_pns_text(reinterpret_cast<const uint8_t*>(t.data()), t.size(), q) == PnsReject::ok);
      require(same(p, q));
    } else {
      const auto bytes = encode_pns_binary(p);
      require(parse_pns_datagram(bytes.data(), bytes.size(), q) == PnsReject::ok);
      require(same(p, q) && q.header.frame_index == p.header.frame_index &&
              std::memcmp(p.values.data(), q.values.data(), 4 * p.values.size()) == 0);
    }
  }
  // The same bytes whole and cut in two, as a host that splits frames sends them.
  PnsAssembler whole, cut;
  whole.add(data, size);
  const size_t at = size > kPnsHeaderSize ? kPnsHeaderSize + (size - kPnsHeaderSize) * 3 / 4 : size / 2;
  const PnsResult first = cut.add(data, at);
  const PnsResult second = cut.add(data + at, size - at);
  if (r == PnsReject::ok && p.header.form != PnsForm::text && at >= kPnsHeaderSize && at < size &&
      !has_pns_header(data + at, size - at)) {
    require(first.status == PnsStatus::pending && second.status == PnsStatus::frame);
    require(std::memcmp(cut.frame().values.data(), p.values.data(), 4 * p.values.size()) == 0);
  }
  cut.flush();
  return 0;
}
