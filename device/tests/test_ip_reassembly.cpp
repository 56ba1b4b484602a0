#include <gtest/gtest.h>

#include <numeric>

#include "io/ip_reassembly.hpp"

using hisc::io::Bytes;
using hisc::io::Ipv4Fragment;
using hisc::io::Ipv4Reassembler;

namespace {
Ipv4Fragment piece(const Bytes& all, uint16_t id, uint32_t offset, size_t size, bool more) {
  Ipv4Fragment f;
  f.src = 1; f.dst = 2; f.id = id; f.protocol = 17;
  f.offset = offset; f.size = size; f.more_fragments = more; f.data = all.data() + offset;
  return f;
}
Bytes payload(size_t n) {
  Bytes b(n);
  std::iota(b.begin(), b.end(), uint8_t(7));
  return b;
}
}  // namespace

TEST(Ipv4Reassembly, InOrderAndOutOfOrder) {
  const Bytes all = payload(3000);
  Ipv4Reassembler r;
  EXPECT_FALSE(r.add(piece(all, 1, 0, 1480, true)));
  EXPECT_FALSE(r.add(piece(all, 1, 2960, 40, false)));  // last arrives before the middle
  auto whole = r.add(piece(all, 1, 1480, 1480, true));
  ASSERT_TRUE(whole);
  EXPECT_EQ(*whole, all);
  EXPECT_EQ(r.stats().reassembled, 1u);
}

TEST(Ipv4Reassembly, InterleavedDatagramsStayApart) {
  const Bytes a = payload(2000), b = payload(2500);
  Ipv4Reassembler r;
  EXPECT_FALSE(r.add(piece(a, 10, 0, 1480, true)));
  EXPECT_FALSE(r.add(piece(b, 11, 0, 1480, true)));
  auto wb = r.add(piece(b, 11, 1480, 1020, false));
  auto wa = r.add(piece(a, 10, 1480, 520, false));
  ASSERT_TRUE(wa && wb);
  EXPECT_EQ(*wa, a);
  EXPECT_EQ(*wb, b);
}

TEST(Ipv4Reassembly, LostFragmentExpiresWithoutUnboundedMemory) {
  const Bytes all = payload(3000);
  Ipv4Reassembler r(4);
  for (uint16_t id = 0; id < 10; ++id) EXPECT_FALSE(r.add(piece(all, id, 0, 1480, true)));
  EXPECT_EQ(r.stats().expired, 6u);
  r.flush();
  EXPECT_EQ(r.stats().expired, 10u);
}

TEST(Ipv4Reassembly, StaleFragmentIsNotGluedToANewDatagram) {
  const Bytes old_payload = payload(3000);
  Bytes fresh = payload(3000);
  fresh[5] ^= 0xff;
  Ipv4Reassembler r;
  auto stale = piece(old_payload, 7, 0, 1480, true);
  stale.time_ns = 0;
  EXPECT_FALSE(r.add(stale));
  auto tail = piece(fresh, 7, 1480, 1520, false);
  tail.time_ns = 5'000'000'000;  // the same IP id five seconds later: a new datagram
  EXPECT_FALSE(r.add(tail));
  auto head = piece(fresh, 7, 0, 1480, true);
  head.time_ns = 5'000'000'100;
  auto whole = r.add(head);
  ASSERT_TRUE(whole);
  EXPECT_EQ(*whole, fresh);
  EXPECT_EQ(r.stats().expired, 1u);
}
