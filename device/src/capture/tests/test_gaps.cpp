#include <arpa/inet.h>
#include <gtest/gtest.h>

#include "capture/gap_counter.hpp"
#include "capture/mocap_attribution.hpp"
#include "capture/sensor_metadata.hpp"
#include "mocap/pns_encode.hpp"
#include "test_util.hpp"

namespace hisc::capture {
namespace {

TEST(Gaps, SequenceCountsSkippedPositionsOnly) {
  SequenceGaps g(100);
  EXPECT_EQ(g.add(10), 0);
  EXPECT_EQ(g.add(11), 0);
  EXPECT_EQ(g.add(14), 2);
  EXPECT_EQ(g.add(12), 0);  // late: not new, not missing
  EXPECT_EQ(g.add(14), 0);  // repeated
  EXPECT_EQ(g.add(15), 0);
  EXPECT_EQ(g.add(5000), 0);  // a restart, not 4984 lost
  EXPECT_EQ(g.add(5002), 1);
  EXPECT_EQ(g.gaps(), 3);
}

// A lidar packet of the rig's metadata with only the ids set: frame id in the header, measurement id in column 0.
std::vector<uint8_t> lidar_packet(const ouster::PacketFormat& f, uint32_t frame_id, int slot) {
  std::vector<uint8_t> p(f.lidar_packet_size, 0);
  p[2] = uint8_t(frame_id & 0xFF);
  p[3] = uint8_t(frame_id >> 8);
  const uint16_t mid = uint16_t(slot * f.columns_per_packet);
  p[size_t(f.layout.packet_header) + 8] = uint8_t(mid & 0xFF);
  p[size_t(f.layout.packet_header) + 9] = uint8_t(mid >> 8);
  return p;
}

TEST(Gaps, LidarPacketsByFrameIdAndMeasurementIdAcrossTheWrap) {
  const auto m = read_metadata_file(test::repo("common/config/ouster_os1_128.json"));
  const ouster::PacketFormat& f = *m->format;
  ASSERT_TRUE(f.lidar_has_header());
  const int per_frame = f.columns_per_frame / f.columns_per_packet;
  LidarGaps g(f);
  int64_t found = 0;
  for (uint32_t frame : {65534u, 65535u, 0u, 1u})
    for (int slot = 0; slot < per_frame; ++slot) {
      if (frame == 65535u && (slot == 3 || slot == 4)) continue;  // two packets lost
      if (frame == 0u && slot == per_frame - 1) continue;          // the last of a frame lost
      const auto p = lidar_packet(f, frame, slot);
      EXPECT_EQ(ouster::lidar_frame_id(f, p.data()), frame);
      found += g.add(p.data());
    }
  EXPECT_EQ(found, 3);
  EXPECT_EQ(g.gaps(), 3);
  // a whole frame missing
  EXPECT_EQ(g.add(lidar_packet(f, 3, 0).data()), per_frame);
}

TEST(Gaps, ImuPacketsBySensorTimestamp) {
  TimestampGaps g(10'000'000);
  EXPECT_EQ(g.add(1'000'000'000), 0);
  EXPECT_EQ(g.add(1'010'000'300), 0);  // jitter is no gap
  EXPECT_EQ(g.add(1'040'000'000), 2);
  EXPECT_EQ(g.add(1'035'000'000), 0);
  EXPECT_EQ(g.add(9'000'000'000), 0);  // 8 s of silence: a restarted sensor
  EXPECT_EQ(g.gaps(), 2);
}

sockaddr_in sender(uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  return a;
}

std::vector<uint8_t> pns_frame(uint32_t avatar, const std::string& name, int64_t frame, size_t values) {
  mocap::PnsPacket p;
  p.header.avatar_index = avatar;
  p.header.avatar_name = name;
  p.header.frame_index = frame;
  p.header.with_displacement = true;
  p.header.with_reference = false;
  p.values.assign(values, 1.5f);
  return mocap::encode_pns_binary(p);
}

TEST(MocapAttribution, HeaderFieldsAndSplitFramesBelongToTheirPerformer) {
  MocapAttributor a;
  const auto whole = pns_frame(1, "second", 41, 180);
  auto r = a.classify(sender(5000), whole.data(), whole.size());
  EXPECT_EQ(r.header.avatar_index, 1);
  EXPECT_EQ(r.header.avatar_name, "second");
  EXPECT_EQ(r.header.frame_index, 41);
  EXPECT_FALSE(r.continuation);

  const auto parts = mocap::split_pns_datagram(pns_frame(0, "wearer", 7, 354));
  ASSERT_EQ(parts.size(), 2u);
  r = a.classify(sender(5000), parts[0].data(), parts[0].size());
  EXPECT_EQ(r.header.avatar_name, "wearer");
  // a continuation from another sender is no part of it
  auto other = a.classify(sender(5001), parts[1].data(), parts[1].size());
  EXPECT_EQ(other.header.avatar_index, -1);
  r = a.classify(sender(5000), parts[1].data(), parts[1].size());
  EXPECT_TRUE(r.continuation);
  EXPECT_EQ(r.header.avatar_index, 0);
  EXPECT_EQ(r.header.frame_index, 7);
  // the frame is complete: more bytes are not its continuation
  r = a.classify(sender(5000), parts[1].data(), parts[1].size());
  EXPECT_EQ(r.header.avatar_index, -1);
}

TEST(MocapAttribution, TextFormAndGarbage) {
  MocapAttributor a;
  const std::string text = "1 second 0.5 1.5 2.5 ||";
  auto r = a.classify(sender(1), reinterpret_cast<const uint8_t*>(text.data()), text.size());
  EXPECT_EQ(r.header.avatar_index, 1);
  EXPECT_EQ(r.header.avatar_name, "second");
  EXPECT_EQ(r.header.frame_index, -1);
  const uint8_t garbage[] = {0xFF, 0xDD, 1, 2, 3};
  EXPECT_EQ(a.classify(sender(1), garbage, sizeof garbage).header.avatar_index, -1);
  MocapAttributor binary_only(MocapForms::binary);
  EXPECT_EQ(binary_only.classify(sender(1), reinterpret_cast<const uint8_t*>(text.data()), text.size())
                .header.avatar_index,
            -1);
}

}  // namespace
}  // namespace hisc::capture
