// Inputs: LCM logs of the capture daemon decode like the pcap they came from; damaged files deliver
// everything before the damage, then fail naming the file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <lcm/lcm-cpp.hpp>

#include "hiscmsg/raw_packet_t.hpp"
#include "hiscmsg/sensor_metadata_t.hpp"
#include "io/lcm_log_reader.hpp"
#include "ouster_util.hpp"

using namespace hisc;
using namespace hisc::ouster;

namespace {

const std::string kLbPcap = test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10_lb_n3.pcap";
const std::string kLbMeta = test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10.json";

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

template <typename Msg>
void write(lcm::LogFile& log, const std::string& channel, const Msg& m, int64_t& n) {
  std::vector<uint8_t> buf(size_t(m.getEncodedSize()));
  m.encode(buf.data(), 0, int(buf.size()));
  lcm::LogEvent e{n++, 1000 + n, channel, int32_t(buf.size()), buf.data()};
  log.writeEvent(&e);
}

// The log the capture daemon writes for a pcap: metadata first, then every datagram on its stream's channel.
std::string write_log(const std::string& name, bool with_metadata) {
  const std::string path = test::scratch_dir() + name;
  lcm::LogFile log(path, "w");
  int64_t n = 0;
  if (with_metadata) {
    hiscmsg::sensor_metadata_t m{};
    m.sensor = "ouster";
    m.json = slurp(kLbMeta);
    m.init_id = 7109750;
    write(log, kMetadataChannel, m, n);
  }
  int64_t seq = 0;
  for (const auto& d : test::read_datagrams(kLbPcap)) {
    hiscmsg::raw_packet_t p{};
    p.host_real_ns = d.time_ns;
    p.seq = seq++;
    p.port = d.dst_port;
    p.source = "169.254.1.2:" + std::to_string(d.src_port);
    p.data = d.payload;
    p.nbytes = int32_t(p.data.size());
    write(log, d.dst_port == 7502 ? kLidarChannel : kImuChannel, p, n);
  }
  return path;
}

void expect_same(const test::DecodedAll& a, const test::DecodedAll& b) {
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t i = 0; i < a.frames.size(); ++i) {
    EXPECT_EQ(a.frames[i].frame_id, b.frames[i].frame_id);
    EXPECT_EQ(a.frames[i].range, b.frames[i].range);
    EXPECT_EQ(a.frames[i].timestamp, b.frames[i].timestamp);
    EXPECT_EQ(a.frames[i].complete, b.frames[i].complete);
  }
  ASSERT_EQ(a.imu.size(), b.imu.size());
  for (size_t i = 0; i < a.imu.size(); ++i) EXPECT_EQ(a.imu[i].accel, b.imu[i].accel);
}

void truncate(const std::string& from, const std::string& to, double fraction) {
  const std::string s = slurp(from);
  std::ofstream(to, std::ios::binary).write(s.data(), std::streamsize(double(s.size()) * fraction));
}

// Decodes until the error: what came before it, and its message.
std::pair<test::DecodedAll, std::string> decode_until_error(const std::string& input, const std::string& meta) {
  PacketSource source(input, meta);
  Decoded d;
  try {
    while (source.next(d)) {
    }
  } catch (const Error& e) {
    return {{source.info(), d.frames, d.imu, source.stats()}, e.what()};
  }
  return {{source.info(), d.frames, d.imu, source.stats()}, ""};
}

TEST(OusterLcmLog, DecodesLikeThePcapWithItsEmbeddedMetadata) {
  const std::string log = write_log("lb_n3.lcm", true);
  EXPECT_TRUE(io::is_lcm_log(log));
  EXPECT_FALSE(io::is_lcm_log(kLbPcap));
  const auto from_log = test::decode_file(log);
  EXPECT_EQ(from_log.info.source, log + " (OUSTER_METADATA)");
  EXPECT_EQ(from_log.info.serial, 122201000998u);
  expect_same(from_log, test::decode_file(kLbPcap, kLbMeta));
  EXPECT_EQ(from_log.stats.lidar_packets, 192u);
  EXPECT_EQ(from_log.stats.imu_packets, 30u);
}

TEST(OusterLcmLog, WithoutEmbeddedMetadataNeedsAFile) {
  const std::string log = write_log("lb_n3_nometa.lcm", false);
  expect_same(test::decode_file(log, kLbMeta), test::decode_file(kLbPcap, kLbMeta));
  try {
    test::decode_file(log);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), log + ": no OUSTER_METADATA message in the log: give the metadata file");
  }
}

TEST(OusterLcmLog, TruncatedLogDeliversWhatCameBeforeTheDamage) {
  const std::string cut = test::scratch_dir() + "lb_n3_cut.lcm";
  truncate(write_log("lb_n3_full.lcm", true), cut, 0.6);
  const auto [before, error] = decode_until_error(cut, "");
  EXPECT_EQ(error.find(cut + ": truncated or damaged after event "), 0u) << error;
  ASSERT_EQ(before.frames.size(), 2u);  // 1795 complete, 1796 open when the log broke off
  EXPECT_TRUE(before.frames[0].complete);
  EXPECT_FALSE(before.frames[1].complete);
  EXPECT_GT(before.imu.size(), 0u);
}

TEST(OusterPcap, TruncatedPcapDeliversWhatCameBeforeTheDamage) {
  const std::string cut = test::scratch_dir() + "lb_n3_cut.pcap";
  truncate(kLbPcap, cut, 0.6);
  const auto [before, error] = decode_until_error(cut, kLbMeta);
  EXPECT_EQ(error.find(cut + ": damaged after record "), 0u) << error;
  ASSERT_EQ(before.frames.size(), 2u);
  EXPECT_TRUE(before.frames[0].complete);
  EXPECT_FALSE(before.frames[1].complete);
}

TEST(OusterPcap, NotAPcapNamesTheFile) {
  const std::string path = test::scratch_dir() + "not_a.pcap";
  std::ofstream(path) << "hello";
  try {
    PacketSource source(path, kLbMeta);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).find(path + ": not a readable pcap file"), 0u) << e.what();
  }
}

}  // namespace
