// Inputs: LCM logs of the capture daemon decode like the pcap they came from, rotated ones as one recording;
// damaged files deliver everything before the damage, then fail naming the file.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <lcm/lcm-cpp.hpp>
#include <memory>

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
// With `split_at` (datagram indices) it is rotated there into NAME-0.lcm, NAME-1.lcm, ..., each file starting
// with the metadata as the daemon's do.
std::vector<std::string> write_logs(const std::string& name, bool with_metadata,
                                    const std::vector<size_t>& split_at = {}) {
  std::vector<std::string> paths;
  std::unique_ptr<lcm::LogFile> log;
  int64_t n = 0;
  auto open_next = [&] {
    const std::string file = split_at.empty() ? name : name + "-" + std::to_string(paths.size()) + ".lcm";
    paths.push_back(test::scratch_dir() + file);
    log = std::make_unique<lcm::LogFile>(paths.back(), "w");
    if (!with_metadata) return;
    hiscmsg::sensor_metadata_t m{};
    m.sensor = "ouster";
    m.json = slurp(kLbMeta);
    m.init_id = 7109750;
    write(*log, kMetadataChannel, m, n);
  };
  open_next();
  const auto datagrams = test::read_datagrams(kLbPcap);
  for (size_t i = 0; i < datagrams.size(); ++i) {
    if (std::find(split_at.begin(), split_at.end(), i) != split_at.end()) open_next();
    const auto& d = datagrams[i];
    hiscmsg::raw_packet_t p{};
    p.host_real_ns = d.time_ns;
    p.seq = int64_t(i);
    p.port = d.dst_port;
    p.source = "169.254.1.2:" + std::to_string(d.src_port);
    p.data = d.payload;
    p.nbytes = int32_t(p.data.size());
    write(*log, d.dst_port == 7502 ? kLidarChannel : kImuChannel, p, n);
  }
  return paths;
}

std::string write_log(const std::string& name, bool with_metadata) { return write_logs(name, with_metadata)[0]; }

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
std::pair<test::DecodedAll, std::string> decode_until_error(const std::vector<std::string>& inputs,
                                                            const std::string& meta) {
  PacketSource source(inputs, meta);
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
  const auto [before, error] = decode_until_error({cut}, "");
  EXPECT_EQ(error.find(cut + ": truncated or damaged after event "), 0u) << error;
  ASSERT_EQ(before.frames.size(), 2u);  // 1795 complete, 1796 open when the log broke off
  EXPECT_TRUE(before.frames[0].complete);
  EXPECT_FALSE(before.frames[1].complete);
  EXPECT_GT(before.imu.size(), 0u);
}

// Datagrams 100 and 150 lie inside the second and third frames: both frames straddle two files.
const std::vector<size_t> kSplits = {100, 150};

TEST(OusterLcmLog, RotatedLogsDecodeAsOneRecording) {
  const auto logs = write_logs("lb_n3_rotated", true, kSplits);
  ASSERT_EQ(logs.size(), 3u);
  const auto [rotated, error] = decode_until_error(logs, "");
  EXPECT_EQ(error, "");
  const auto whole = test::decode_file(kLbPcap, kLbMeta);
  expect_same(rotated, whole);
  EXPECT_EQ(rotated.stats.lidar_packets, 192u);
  EXPECT_EQ(rotated.stats.imu_packets, 30u);
  EXPECT_TRUE(std::all_of(rotated.frames.begin(), rotated.frames.end(), [](const auto& f) { return f.complete; }));
}

TEST(OusterLcmLog, DamageInAMiddleLogNamesItAndEndsTheRecordingThere) {
  const auto logs = write_logs("lb_n3_rotated_cut", true, kSplits);
  std::filesystem::resize_file(logs[1], std::filesystem::file_size(logs[1]) / 2);
  const auto [before, error] = decode_until_error(logs, "");
  EXPECT_EQ(error.find(logs[1] + ": truncated or damaged after event "), 0u) << error;
  const auto whole = test::decode_file(kLbPcap, kLbMeta);
  ASSERT_EQ(before.frames.size(), 2u);  // the first whole, the second cut off inside the middle file
  EXPECT_EQ(before.frames[0].range, whole.frames[0].range);
  EXPECT_EQ(before.frames[1].frame_id, whole.frames[1].frame_id);
  EXPECT_FALSE(before.frames[1].complete);
}

TEST(OusterLcmLog, AMissingLogIsNamedBeforeAnythingIsRead) {
  const auto logs = write_logs("lb_n3_rotated_missing", true, kSplits);
  const std::string missing = test::scratch_dir() + "lb_n3_rotated_missing-9.lcm";
  try {
    PacketSource source({logs[0], missing, logs[2]});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), missing + ": no such file");
  }
}

TEST(OusterPcap, TruncatedPcapDeliversWhatCameBeforeTheDamage) {
  const std::string cut = test::scratch_dir() + "lb_n3_cut.pcap";
  truncate(kLbPcap, cut, 0.6);
  const auto [before, error] = decode_until_error({cut}, kLbMeta);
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
