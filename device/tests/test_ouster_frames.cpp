// Frame assembly (docs/ouster.md "Frames") on lb_n3 packets dropped, reordered, repeated and edited in-test.
// The expected valid columns and sums are ouster-sdk 1.0.1's output for the same edits, except where the
// project differs on purpose (frames still open at the end are emitted).
#include <gtest/gtest.h>

#include <functional>

#include "io/bytes.hpp"
#include "ouster_util.hpp"

using namespace hisc;
using namespace hisc::ouster;

namespace {

using Datagrams = std::vector<io::Datagram>;

struct Lb {
  SensorInfo info;
  Datagrams all;
  std::vector<size_t> lidar;  // indices of the lidar datagrams in `all`
};

const Lb& lb() {
  static const Lb data = [] {
    Lb d;
    d.info = load_metadata(test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10.json");
    d.all = test::read_datagrams(test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10_lb_n3.pcap");
    for (size_t i = 0; i < d.all.size(); ++i)
      if (d.all[i].payload.size() != 48) d.lidar.push_back(i);
    return d;
  }();
  return data;
}

size_t L(size_t i) { return lb().lidar.at(i); }

// Python-style list edits, so each case reads like the recipe that made the SDK's output.
io::Datagram pop(Datagrams& x, size_t i) {
  io::Datagram d = x.at(i);
  x.erase(x.begin() + long(i));
  return d;
}
void insert(Datagrams& x, size_t i, const io::Datagram& d) { x.insert(x.begin() + long(i), d); }

struct Expected {
  std::vector<uint32_t> ids;
  std::vector<int> valid;
  std::vector<bool> complete;
  std::vector<uint64_t> range_sums;  // empty: not checked
};

struct Case {
  const char* name;
  std::function<void(Datagrams&)> edit;
  Expected expected;
  uint64_t late = 0, duplicate = 0;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

const std::vector<uint32_t> kIds = {1795, 1796, 1797};
const std::vector<uint64_t> kSums = {1695188032, 1691787376, 1701150736};

class FrameCase : public testing::TestWithParam<Case> {};

TEST_P(FrameCase, MatchesTheRules) {
  const Case& c = GetParam();
  Datagrams x = lb().all;
  c.edit(x);
  const auto r = test::decode_datagrams(lb().info, x);
  std::vector<uint32_t> ids;
  std::vector<int> valid;
  std::vector<bool> complete;
  std::vector<uint64_t> sums;
  for (const auto& f : r.frames) {
    ids.push_back(f.frame_id);
    valid.push_back(test::valid_columns(f));
    complete.push_back(f.complete);
    sums.push_back(test::sum(f.range));
  }
  EXPECT_EQ(ids, c.expected.ids);
  EXPECT_EQ(valid, c.expected.valid);
  EXPECT_EQ(complete, c.expected.complete);
  if (!c.expected.range_sums.empty()) EXPECT_EQ(sums, c.expected.range_sums);
  EXPECT_EQ(r.stats.frames.late, c.late);
  EXPECT_EQ(r.stats.frames.duplicate, c.duplicate);
}

std::vector<Case> cases() {
  const std::vector<bool> all{true, true, true};
  const std::vector<int> full{1024, 1024, 1024};
  return {
      {"untouched", [](Datagrams&) {}, {kIds, full, all, kSums}},
      {"drop",
       [](Datagrams& x) {
         for (size_t i : {L(127), L(9), L(8), L(7), L(6), L(5)}) pop(x, i);
       },
       {kIds, {944, 1008, 1024}, {false, false, true}, {1509596232, 1677943592, 1701150736}}},
      {"swap", [](Datagrams& x) { std::swap(x[L(3)], x[L(10)]); }, {kIds, full, all, kSums}},
      {"late", [](Datagrams& x) { insert(x, L(66), pop(x, L(63))); }, {kIds, full, all, kSums}},
      {"early", [](Datagrams& x) { insert(x, L(60), pop(x, L(64))); }, {kIds, full, all, kSums}},
      {"future", [](Datagrams& x) { insert(x, L(70), pop(x, L(130))); }, {kIds, full, all, kSums}},
      {"midstart",
       [](Datagrams& x) {
         for (int i = 19; i >= 0; --i) pop(x, L(size_t(i)));
       },
       {kIds, {704, 1024, 1024}, {false, true, true}, {1128992496, 1691787376, 1701150736}}},
      {"verylate", [](Datagrams& x) { x.push_back(pop(x, L(10))); },
       {kIds, {1008, 1024, 1024}, {false, true, true}, {1664690232, 1691787376, 1701150736}}, 1},
      {"duplicate", [](Datagrams& x) { insert(x, L(5) + 1, x[L(5)]); }, {kIds, full, all, kSums}, 0, 1},
      {"reorder_window_overflow",  // 5 packets of 1796 before the last 6 of 1795: 1795 goes at the 4th
       [](Datagrams& x) {
         Datagrams moved;
         for (size_t i = 64; i < 69; ++i) moved.push_back(x[L(i)]);
         for (size_t i = 68; i >= 64; --i) pop(x, L(i));
         for (size_t k = 0; k < moved.size(); ++k) insert(x, L(58) + k, moved[k]);
       },
       {kIds, {928, 1024, 1024}, {false, true, true}, {1534734152, 1691787376, 1701150736}}, 6},
      {"partial_at_end",  // ouster-sdk loses the 2 packets of 1797 it had cached; they are emitted here
       [](Datagrams& x) {
         const size_t cut = L(130);
         x.resize(cut);
         pop(x, L(100));
       },
       {kIds, {1024, 1008, 32}, {true, false, false}, {}}},
      {"frame_id_wrap",
       [](Datagrams& x) {
         for (size_t i : lb().lidar) {
           const uint16_t id = io::read_le<uint16_t>(x[i].payload.data() + 2);
           const uint16_t wrapped = uint16_t(id - 1797);  // 1795, 1796, 1797 -> 65534, 65535, 0
           std::memcpy(x[i].payload.data() + 2, &wrapped, 2);
         }
       },
       {{65534, 65535, 0}, full, all, kSums}},
      {"invalid_column",
       [](Datagrams& x) { x[L(3)].payload[32 + 5 * (12 + 128 * 4) + 10] &= 0xFE; },
       {kIds, {1023, 1024, 1024}, all, {1693375936, 1691787376, 1701150736}}},
      {"two_newer_frames",  // a 1797 packet, then 1796: 1795 cannot wait for both
       [](Datagrams& x) {
         insert(x, L(52), pop(x, L(64)));  // first the later move: the indices before L(64) stay put
         insert(x, L(50), pop(x, L(130)));
       },
       {kIds, {832, 1024, 1024}, {false, true, true}, {}}, 12},
  };
}

INSTANTIATE_TEST_SUITE_P(Lb, FrameCase, testing::ValuesIn(cases()), [](const auto& info) { return info.param.name; });

TEST(FrameAssembler, PartialFrameAtTheEndKeepsItsColumns) {
  Datagrams x = lb().all;
  x.resize(L(130));  // 1797 has 2 packets
  const auto cut = test::decode_datagrams(lb().info, x);
  const auto whole = test::decode_datagrams(lb().info, lb().all);
  ASSERT_EQ(cut.frames.size(), 3u);
  const LidarFrame& a = cut.frames[2];
  const LidarFrame& b = whole.frames[2];
  for (int r = 0; r < a.height; ++r)
    for (int c = 0; c < a.width; ++c) {
      const size_t i = size_t(r) * size_t(a.width) + size_t(c);
      ASSERT_EQ(a.range[i], c < 32 ? b.range[i] : 0u);
    }
  EXPECT_EQ(a.packets, 2);
}

TEST(FrameAssembler, WindowedFrameCompletesAtItsLastSlot) {
  const auto d = test::decode_file(test::ouster_pcaps() + "windowed_frame1.pcap",
                                   test::ouster_pcaps() + "windowed_frame1_0.json");
  ASSERT_EQ(d.frames.size(), 1u);
  EXPECT_TRUE(d.frames[0].complete);
  EXPECT_EQ(d.frames[0].packets, 17);  // slots 0..16 cover columns 1..256
}

}  // namespace
