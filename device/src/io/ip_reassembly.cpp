#include "io/ip_reassembly.hpp"

#include <algorithm>

namespace hisc::io {

namespace {

// Returns the assembled payload when the pieces cover [0, total) without holes.
std::optional<Bytes> try_assemble(const std::map<uint32_t, Bytes>& pieces, uint32_t total) {
  Bytes out;
  out.reserve(total);
  uint32_t covered = 0;
  for (const auto& [offset, bytes] : pieces) {
    if (offset > covered) return std::nullopt;
    const uint32_t end = offset + static_cast<uint32_t>(bytes.size());
    if (end > covered) {
      out.insert(out.end(), bytes.begin() + (covered - offset), bytes.end());
      covered = end;
    }
  }
  if (covered < total) return std::nullopt;
  out.resize(total);
  return out;
}

}  // namespace

std::optional<Bytes> Ipv4Reassembler::add(const Ipv4Fragment& f) {
  const Key key{f.src, f.dst, f.id, f.protocol};
  auto [it, inserted] = pending_.try_emplace(key);
  Pending& p = it->second;
  if (!inserted && f.time_ns - p.last_time_ns > timeout_ns_) {
    p = Pending{};
    ++stats_.expired;
    inserted = true;
  }
  if (inserted) p.order = counter_++;
  p.last_time_ns = f.time_ns;
  auto& piece = p.pieces[f.offset];
  if (!piece.empty() && (piece.size() != f.size || !std::equal(piece.begin(), piece.end(), f.data)))
    ++stats_.overlapping;
  piece.assign(f.data, f.data + f.size);
  if (!f.more_fragments) p.total = f.offset + static_cast<uint32_t>(f.size);

  if (p.total) {
    if (auto whole = try_assemble(p.pieces, *p.total)) {
      pending_.erase(it);
      ++stats_.reassembled;
      return whole;
    }
  }
  if (pending_.size() > max_pending_) {
    // Bounded memory: the oldest incomplete datagram is given up.
    auto oldest = std::min_element(pending_.begin(), pending_.end(), [](const auto& a, const auto& b) {
      return a.second.order < b.second.order;
    });
    pending_.erase(oldest);
    ++stats_.expired;
  }
  return std::nullopt;
}

void Ipv4Reassembler::flush() {
  stats_.expired += pending_.size();
  pending_.clear();
}

}  // namespace hisc::io
