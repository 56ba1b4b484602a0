// Replay sources: a pcap's datagrams by port, a BVH file as PN Studio frames, a capture log's sensor datagrams,
// and the merged, looping timeline.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <hiscmsg/mocap_datagram_t.hpp>
#include <hiscmsg/raw_packet_t.hpp>
#include <hiscmsg/sensor_metadata_t.hpp>
#include <lcm/lcm-cpp.hpp>

#include "io/pcap_reader.hpp"
#include "mocap/pns_datagram.hpp"
#include "replay/bvh_source.hpp"
#include "replay/log_source.hpp"
#include "replay/pcap_source.hpp"
#include "replay/timeline.hpp"
#include "replay/tests/list_source.hpp"

using namespace hisc;
using namespace hisc::replay;
using hisc::replay::test_support::ListSource;

namespace {

std::string shared_pcaps() {
  const char* env = std::getenv("HISC_SHARED_DATA");
  return std::string(env && *env ? env : HISC_SOURCE_DIR "/../shared/data") + "/ouster/pcaps/";
}

std::string temp_path(const std::string& name) {
  return testing::TempDir() + "replay_tests_" + std::to_string(getpid()) + "_" + name;
}


Outgoing item(int64_t t, Stream s, uint8_t tag) { return {t, s, io::Bytes{tag}}; }

}  // namespace

TEST(PcapSource, SplitsByDestinationPortFromTimeZero) {
  const std::string path = shared_pcaps() + "OS-0-32-U1_v2.2.0_1024x10.pcap";
  io::PcapReader reader(path);
  std::vector<io::Datagram> all;
  for (io::Datagram d; reader.next(d);) all.push_back(d);
  ASSERT_FALSE(all.empty());

  PcapSource source(path, 7502, 7503);
  std::vector<Outgoing> got;
  for (Outgoing o; source.next(o);) got.push_back(o);
  size_t lidar = 0, imu = 0, k = 0;
  for (const auto& d : all) {
    if (d.dst_port != 7502 && d.dst_port != 7503) continue;
    ASSERT_LT(k, got.size());
    EXPECT_EQ(got[k].payload, d.payload);
    EXPECT_EQ(got[k].stream, d.dst_port == 7502 ? Stream::lidar : Stream::imu);
    EXPECT_EQ(got[k].time_ns, d.time_ns - all.front().time_ns);
    (d.dst_port == 7502 ? lidar : imu)++;
    ++k;
  }
  EXPECT_EQ(k, got.size());
  EXPECT_GT(lidar, 0u);
  EXPECT_GT(imu, 0u);
  EXPECT_EQ(source.skipped(), all.size() - got.size());

  source.rewind();
  Outgoing first;
  ASSERT_TRUE(source.next(first));
  EXPECT_EQ(first.payload, got.front().payload);
  EXPECT_EQ(first.time_ns, 0);
}

TEST(BvhSource, FramesArePnStudioBinaryDatagrams) {
  const std::string path = temp_path("walk.bvh");
  std::ofstream(path) << "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition "
                         "Yrotation Xrotation Zrotation\n End Site\n {\n OFFSET 0 1 0\n }\n}\n"
                         "MOTION\nFrames: 3\nFrame Time: 0.008333\n1 2 3 4 5 6\n7 8 9 10 11 12\n0.1 0.2 0.3 0.4 0.5 0.6\n";
  BvhSource source(path, 1, "second");
  std::vector<Outgoing> got;
  for (Outgoing o; source.next(o);) got.push_back(o);
  std::filesystem::remove(path);
  ASSERT_EQ(got.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(got[k].stream, Stream::mocap);
    EXPECT_EQ(got[k].time_ns, std::llround(k * 0.008333 * 1e9));
    mocap::PnsPacket p;
    ASSERT_EQ(mocap::parse_pns_datagram(got[k].payload.data(), got[k].payload.size(), p), mocap::PnsReject::ok);
    EXPECT_EQ(p.header.form, mocap::PnsForm::binary);
    EXPECT_EQ(p.header.avatar_index, 1u);
    EXPECT_EQ(p.header.avatar_name, "second");
    EXPECT_EQ(p.header.frame_index, int64_t(k));
    EXPECT_EQ(p.header.with_displacement, true);
    EXPECT_EQ(p.header.with_reference, false);
    EXPECT_EQ(p.values, std::vector<float>(source.motion().frame(k), source.motion().frame(k) + 6));
  }
}

TEST(LogSource, SendsSensorDatagramsTimedByHostReceiveTime) {
  const std::string path = temp_path("capture.lcm");
  {
    lcm::LogFile log(path, "w");
    int64_t event = 0;
    auto write = [&](const std::string& channel, const auto& m) {
      std::vector<uint8_t> buf(m.getEncodedSize());
      m.encode(buf.data(), 0, int(buf.size()));
      lcm::LogEvent e{event++, 1000 + event, channel, int32_t(buf.size()), buf.data()};
      log.writeEvent(&e);
    };
    hiscmsg::sensor_metadata_t meta{};
    meta.json = "{}";
    write("OUSTER_METADATA", meta);
    hiscmsg::raw_packet_t lidar{};
    lidar.host_mono_ns = 5000;
    lidar.data = {1, 2, 3};
    lidar.nbytes = 3;
    write("OUSTER_LIDAR", lidar);
    hiscmsg::mocap_datagram_t mocap{};
    mocap.host_mono_ns = 7000;
    mocap.data = {9};
    mocap.nbytes = 1;
    write("MOCAP", mocap);
    hiscmsg::raw_packet_t imu{};
    imu.host_mono_ns = 8000;
    imu.data = {4, 5};
    imu.nbytes = 2;
    write("OUSTER_IMU", imu);
  }
  LogSource source(path);
  std::vector<Outgoing> got;
  for (Outgoing o; source.next(o);) got.push_back(o);
  std::filesystem::remove(path);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(source.skipped(), 1u);
  EXPECT_EQ(got[0].stream, Stream::lidar);
  EXPECT_EQ(got[0].payload, (io::Bytes{1, 2, 3}));
  EXPECT_EQ(got[0].time_ns, 0);
  EXPECT_EQ(got[1].stream, Stream::mocap);
  EXPECT_EQ(got[1].time_ns, 2000);
  EXPECT_EQ(got[2].stream, Stream::imu);
  EXPECT_EQ(got[2].payload, (io::Bytes{4, 5}));
  EXPECT_EQ(got[2].time_ns, 3000);
}

TEST(Timeline, MergesInTimeOrderAndLoopsAllTogether) {
  std::vector<std::unique_ptr<Source>> sources;
  sources.push_back(std::make_unique<ListSource>(
      std::vector<Outgoing>{item(0, Stream::lidar, 1), item(20, Stream::lidar, 2), item(40, Stream::lidar, 3)}));
  sources.push_back(std::make_unique<ListSource>(
      std::vector<Outgoing>{item(10, Stream::mocap, 4), item(50, Stream::mocap, 5)}));
  Timeline timeline(std::move(sources), true);
  std::vector<int64_t> times;
  std::vector<uint8_t> tags;
  for (int i = 0; i < 10; ++i) {
    Outgoing o;
    ASSERT_TRUE(timeline.next(o));
    times.push_back(o.time_ns);
    tags.push_back(o.payload[0]);
  }
  const int64_t period = 50 + 1000000;
  EXPECT_EQ(tags, (std::vector<uint8_t>{1, 4, 2, 3, 5, 1, 4, 2, 3, 5}));
  EXPECT_EQ(times, (std::vector<int64_t>{0, 10, 20, 40, 50, period, period + 10, period + 20, period + 40,
                                         period + 50}));
  EXPECT_EQ(timeline.loops_done(), 1);
}

TEST(Timeline, EndsWithoutLoop) {
  std::vector<std::unique_ptr<Source>> sources;
  sources.push_back(std::make_unique<ListSource>(std::vector<Outgoing>{item(0, Stream::imu, 1)}));
  sources.push_back(std::make_unique<ListSource>(std::vector<Outgoing>{}));
  Timeline timeline(std::move(sources), false);
  Outgoing o;
  EXPECT_TRUE(timeline.next(o));
  EXPECT_FALSE(timeline.next(o));
}

TEST(Timeline, GivesOnlyTheWantedStreams) {
  std::vector<std::unique_ptr<Source>> sources;
  sources.push_back(std::make_unique<ListSource>(std::vector<Outgoing>{
      item(0, Stream::lidar, 1), item(1, Stream::mocap, 2), item(2, Stream::imu, 3), item(3, Stream::mocap, 4)}));
  Timeline timeline(std::move(sources), false, {false, true, true});
  std::vector<uint8_t> tags;
  for (Outgoing o; timeline.next(o);) tags.push_back(o.payload[0]);
  EXPECT_EQ(tags, (std::vector<uint8_t>{2, 3, 4}));
}
