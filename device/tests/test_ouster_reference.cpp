// The shared real pcaps decoded as ouster-sdk 1.0.1 decodes them: the reference npz exactly (xyz within 1e-9),
// and the other pcaps against summaries of the SDK's output.
#include <gtest/gtest.h>

#include <cmath>

#include "io/npz_reader.hpp"
#include "ouster/xyz_lut.hpp"
#include "ouster_util.hpp"

using namespace hisc;
using namespace hisc::ouster;
using hisc::test::DecodedAll;

namespace {

template <typename T, typename F>
std::vector<T> gather(const std::vector<LidarFrame>& frames, F field) {
  std::vector<T> out;
  for (const auto& f : frames) {
    const auto& v = field(f);
    out.insert(out.end(), v.begin(), v.end());
  }
  return out;
}

struct Reference {
  const char* name;
  const char* meta;
};

void PrintTo(const Reference& r, std::ostream* os) { *os << r.name; }

std::string test_name(std::string s) {
  for (char& c : s)
    if (!std::isalnum((unsigned char)c)) c = '_';
  return s;
}

class ReferenceTest : public testing::TestWithParam<Reference> {};

TEST_P(ReferenceTest, ReproducesTheReferenceDump) {
  const Reference ref = GetParam();
  const auto npz = io::read_npz(test::ouster_reference() + ref.name + ".npz");
  const DecodedAll d = test::decode_file(test::ouster_pcaps() + ref.name + ".pcap", test::ouster_pcaps() + ref.meta);

  std::vector<int64_t> ids;
  for (const auto& f : d.frames) ids.push_back(f.frame_id);
  EXPECT_EQ(ids, npz.at("frame_id").values<int64_t>());
  const size_t h = size_t(d.info.format.pixels_per_column), w = size_t(d.info.format.columns_per_frame);
  EXPECT_EQ(npz.at("range").shape, (std::vector<size_t>{d.frames.size(), h, w}));
  EXPECT_EQ(gather<uint32_t>(d.frames, [](auto& f) { return f.range; }), npz.at("range").values<uint32_t>());
  EXPECT_EQ(gather<uint64_t>(d.frames, [](auto& f) { return f.timestamp; }), npz.at("timestamp").values<uint64_t>());
  EXPECT_EQ(gather<uint16_t>(d.frames, [](auto& f) { return f.measurement_id; }),
            npz.at("measurement_id").values<uint16_t>());
  EXPECT_EQ(gather<uint32_t>(d.frames, [](auto& f) { return f.status; }), npz.at("status").values<uint32_t>());
  EXPECT_EQ(name(d.info.format.lidar_profile), npz.at("profile").text());
  EXPECT_EQ(d.info.lidar_mode, npz.at("lidar_mode").text());

  std::vector<uint64_t> ts;
  std::vector<double> accel, gyro;
  for (const auto& s : d.imu) {
    ts.push_back(s.timestamp);
    accel.insert(accel.end(), s.accel.data(), s.accel.data() + 3);
    gyro.insert(gyro.end(), s.gyro.data(), s.gyro.data() + 3);
  }
  EXPECT_EQ(ts, npz.at("imu_ts").values<uint64_t>());
  EXPECT_EQ(accel, npz.at("imu_accel").values<double>());
  EXPECT_EQ(gyro, npz.at("imu_gyro").values<double>());

  const XyzLut lut = make_xyz_lut(d.info);
  const std::vector<double> expected = npz.at("xyz").values<double>();
  ASSERT_EQ(expected.size(), d.frames.size() * h * w * 3);
  double worst = 0;
  for (size_t f = 0; f < d.frames.size(); ++f) {
    const std::vector<double> xyz = range_to_xyz(lut, d.frames[f].range);
    for (size_t i = 0; i < xyz.size(); ++i) {
      worst = std::max(worst, std::abs(xyz[i] - expected[f * xyz.size() + i]));
      if (d.frames[f].range[i / 3] == 0) ASSERT_EQ(xyz[i], 0.0);
    }
  }
  EXPECT_LE(worst, 1e-9);
  RecordProperty("max_xyz_error", std::to_string(worst));
  std::printf("%s: max |xyz - reference| = %.3g\n", ref.name, worst);
}

INSTANTIATE_TEST_SUITE_P(
    Ouster, ReferenceTest,
    testing::Values(Reference{"OS-0-32-U1_v2.2.0_1024x10", "OS-0-32-U1_v2.2.0_1024x10.json"},
                    Reference{"OS-1-128_v2.3.0_1024x10_lb_n3", "OS-1-128_v2.3.0_1024x10.json"},
                    Reference{"OS-1-32-G_v2.1.1_1024x10", "OS-1-32-G_v2.1.1_1024x10.json"},
                    Reference{"crc_test", "crc_test.json"},
                    Reference{"imu_zm_no_lidar", "imu_zm_no_lidar_0.json"},
                    Reference{"shot_limiting_test", "shot_limiting_test.json"}),
    [](const auto& info) { return test_name(info.param.name); });

// ouster-sdk 1.0.1 on the pcaps without a reference: per frame its id, valid columns and array sums.
struct SdkSummary {
  const char* pcap;
  const char* meta;
  uint32_t frame_id;
  int valid;
  bool complete;
  uint64_t range_sum, range2_sum, timestamp_sum;
};

void PrintTo(const SdkSummary& s, std::ostream* os) { *os << s.pcap << " with " << s.meta; }

class SdkSummaryTest : public testing::TestWithParam<SdkSummary> {};

TEST_P(SdkSummaryTest, MatchesOusterSdk) {
  const SdkSummary s = GetParam();
  const DecodedAll d = test::decode_file(test::ouster_pcaps() + s.pcap, test::ouster_pcaps() + s.meta);
  ASSERT_EQ(d.frames.size(), 1u);
  const LidarFrame& f = d.frames[0];
  EXPECT_EQ(f.frame_id, s.frame_id);
  EXPECT_EQ(test::valid_columns(f), s.valid);
  EXPECT_EQ(f.complete, s.complete);
  EXPECT_EQ(test::sum(f.range), s.range_sum);
  EXPECT_EQ(test::sum(f.range2), s.range2_sum);
  EXPECT_EQ(test::sum(f.timestamp), s.timestamp_sum);
}

INSTANTIATE_TEST_SUITE_P(
    Ouster, SdkSummaryTest,
    testing::Values(
        SdkSummary{"duplicate_id.pcap", "duplicate_id.json", 1778, 16, false, 68317528, 0, 8706609995779702016ull},
        SdkSummary{"OS-1-128_767798045_1024x10_20230712_120049.pcap", "OS-1-128_767798045_1024x10_20230712_120049.json",
                   229, 128, false, 13017424, 1308416, 82924312396264ull},
        SdkSummary{"OS-0-128-U1_v2.3.0_1024x10.pcap", "OS-0-128-U1_v2.3.0_1024x10.json", 1491, 1024, true, 826026376,
                   0, 1497712003754470ull},
        SdkSummary{"OS-2-128-U1_v2.3.0_1024x10.pcap", "OS-2-128-U1_v2.3.0_1024x10.json", 1259, 1024, true,
                   2210930148, 0, 784124899493490ull},
        SdkSummary{"OS-2-32-U0_v2.0.0_1024x10.pcap", "OS-2-32-U0_v2.0.0_1024x10.json", 5424, 1024, true, 586141810, 0,
                   475697143999660ull},
        SdkSummary{"OS-0-32-U1_v2.2.0_1024x10-single-packet.pcap", "OS-0-32-U1_v2.2.0_1024x10.json", 1453, 16, false,
                   983655, 0, 8253082019030ull},
        SdkSummary{"same_ports_legacy.pcap", "same_ports_legacy.1.json", 457, 16, false, 783844, 0, 2140635486872ull},
        SdkSummary{"same_ports_legacy.pcap", "same_ports_legacy.2.json", 185, 16, false, 24460, 0,
                   193649362043750ull},
        SdkSummary{"windowed_frame1.pcap", "windowed_frame1_0.json", 1553, 256, true, 31850624, 0,
                   221728106994831ull}),
    [](const auto& info) { return test_name(info.param.meta); });

TEST(OusterPcaps, SamePortsLegacyCountsTheOtherSensorsPacketAsWrongSize) {
  const DecodedAll one = test::decode_file(test::ouster_pcaps() + "same_ports_legacy.pcap",
                                           test::ouster_pcaps() + "same_ports_legacy.1.json");
  EXPECT_EQ(one.stats.lidar_rejects[size_t(Reject::truncated)], 1u);  // the 64-beam sensor's 12608 B
  const DecodedAll two = test::decode_file(test::ouster_pcaps() + "same_ports_legacy.pcap",
                                           test::ouster_pcaps() + "same_ports_legacy.2.json");
  EXPECT_EQ(two.stats.lidar_rejects[size_t(Reject::oversized)], 1u);  // the 128-beam sensor's 24896 B
}

TEST(OusterPcaps, CrcTestPacketsAllPassTheirCrc) {
  const DecodedAll d = test::decode_file(test::ouster_pcaps() + "crc_test.pcap");
  EXPECT_EQ(d.stats.lidar_packets, 34u);
  EXPECT_EQ(d.stats.lidar_rejects[size_t(Reject::bad_crc)], 0u);
  EXPECT_TRUE(d.frames[0].complete);
  EXPECT_FALSE(d.frames[1].complete);  // 2 packets of frame 255 at the end of the capture
}

TEST(OusterPcaps, ImuOnlyCaptureHasNoFramesAndIgnoresTheZonePacket) {
  const DecodedAll d = test::decode_file(test::ouster_pcaps() + "imu_zm_no_lidar.pcap",
                                         test::ouster_pcaps() + "imu_zm_no_lidar_0.json");
  EXPECT_TRUE(d.frames.empty());
  EXPECT_EQ(d.imu.size(), 64u);
  EXPECT_EQ(d.stats.imu_packets, 8u);
  EXPECT_EQ(d.stats.other_port, 1u);  // the 680 B zone packet on 7514
}

TEST(OusterPcaps, EmptyCaptureGivesNothing) {
  const DecodedAll d = test::decode_file(test::ouster_pcaps() + "empty_pcap.pcap");
  EXPECT_TRUE(d.frames.empty());
  EXPECT_TRUE(d.imu.empty());
  EXPECT_EQ(d.stats.lidar_packets + d.stats.imu_packets + d.stats.other_port, 0u);
}

TEST(OusterPcaps, PcapWithoutMetadataBesideItNamesTheMissingFile) {
  try {
    test::decode_file(test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10_lb_n3.pcap");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("lb_n3.json does not exist"), std::string::npos) << e.what();
  }
}

}  // namespace
