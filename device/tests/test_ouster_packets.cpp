// Packet checks: header fields, CRC rule, and bad datagrams counted per reason, never fatal.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "io/bytes.hpp"
#include "ouster/crc64.hpp"
#include "ouster/lidar_packet.hpp"
#include "ouster_util.hpp"

using namespace hisc;
using namespace hisc::ouster;

namespace {

const std::string kLbPcap = "OS-1-128_v2.3.0_1024x10_lb_n3.pcap";
const std::string kLbMeta = "OS-1-128_v2.3.0_1024x10.json";

SensorInfo meta(const std::string& name) { return load_metadata(test::ouster_pcaps() + name); }

std::vector<io::Datagram> datagrams(const std::string& name) {
  return test::read_datagrams(test::ouster_pcaps() + name);
}

std::vector<size_t> of_size(const std::vector<io::Datagram>& d, size_t size) {
  std::vector<size_t> out;
  for (size_t i = 0; i < d.size(); ++i)
    if (d[i].payload.size() == size) out.push_back(i);
  return out;
}

size_t first_of_size(const std::vector<io::Datagram>& d, size_t size) { return of_size(d, size).at(0); }

TEST(OusterPacketFormat, SizesOfEveryProfile) {
  DataFormat f;
  f.pixels_per_column = 128;
  f.columns_per_packet = 16;
  const std::vector<std::pair<LidarProfile, size_t>> sizes = {
      {LidarProfile::LEGACY, 24896},
      {LidarProfile::RNG19_RFL8_SIG16_NIR16, 24832},
      {LidarProfile::RNG19_RFL8_SIG16_NIR16_DUAL, 33024},
      {LidarProfile::RNG15_RFL8_NIR8, 8448},
      {LidarProfile::FUSA_RNG15_RFL8_NIR8_DUAL, 16640},
      {LidarProfile::RNG15_RFL8_NIR8_DUAL, 16640},
      {LidarProfile::RNG19_RFL8_SIG16_NIR16_ZONE16, 24832},
      {LidarProfile::RNG15_RFL8_NIR8_ZONE16, 16640},
      {LidarProfile::OFF, 0},
  };
  for (const auto& [profile, size] : sizes) {
    f.lidar_profile = profile;
    EXPECT_EQ(lidar_packet_size(f), size) << name(profile);
  }
  f.pixels_per_column = 32;
  f.lidar_profile = LidarProfile::LEGACY;
  EXPECT_EQ(lidar_packet_size(f), 6464u);
  f.imu_profile = ImuProfile::ACCEL32_GYRO32_NMEA;
  f.imu_measurements_per_packet = 4;
  EXPECT_EQ(imu_packet_size(f), 308u);
  f.imu_profile = ImuProfile::OFF;
  EXPECT_EQ(imu_packet_size(f), 0u);
}

TEST(OusterPacketFormat, HeaderFieldsOfRealPackets) {
  const auto shot = datagrams("shot_limiting_test.pcap");
  const uint8_t* p = shot.at(0).payload.data();
  EXPECT_EQ(header_packet_type(HeaderType::STANDARD, p), 1);
  EXPECT_EQ(header_frame_id(HeaderType::STANDARD, p), 9496u);
  EXPECT_EQ(header_init_id(HeaderType::STANDARD, p), 15109686u);
  EXPECT_EQ(header_serial(HeaderType::STANDARD, p), 122406002141u);

  const std::string fusa_name = "OS-1-128_767798045_1024x10_20230712_120049";
  const PacketFormat fusa = make_packet_format(meta(fusa_name + ".json"));
  const auto fusa_packets = datagrams(fusa_name + ".pcap");
  const uint8_t* q = fusa_packets.at(first_of_size(fusa_packets, 16640)).payload.data();
  EXPECT_EQ(fusa.header, HeaderType::FUSA);
  EXPECT_EQ(fusa.max_frame_id, 0xFFFFFFFFu);
  EXPECT_EQ(lidar_frame_id(fusa, q), 229u);
  EXPECT_EQ(header_init_id(HeaderType::FUSA, q), 390076u);
  EXPECT_EQ(header_serial(HeaderType::FUSA, q), 122246000293u);

  const PacketFormat legacy = make_packet_format(meta("OS-1-32-G_v2.1.1_1024x10.json"));
  const auto legacy_packets = datagrams("OS-1-32-G_v2.1.1_1024x10.pcap");
  const uint8_t* l = legacy_packets.at(0).payload.data();
  EXPECT_EQ(lidar_frame_id(legacy, l), 638u);
  EXPECT_EQ(lidar_column(legacy, l, 0).status, 0xFFFFFFFFu);  // kept raw
  EXPECT_EQ(packet_slot(legacy, l), 0);
}

TEST(OusterPacketFormat, FrameIdDiffWraps) {
  PacketFormat f;
  f.max_frame_id = 0xFFFF;
  EXPECT_EQ(frame_id_diff(f, 65535, 0), 1);
  EXPECT_EQ(frame_id_diff(f, 0, 65535), -1);
  EXPECT_EQ(frame_id_diff(f, 10, 5), -5);
  EXPECT_EQ(frame_id_diff(f, 1795, 1797), 2);
  f.max_frame_id = 0xFFFFFFFF;
  EXPECT_EQ(frame_id_diff(f, 0xFFFFFFFF, 1), 2);
  EXPECT_EQ(frame_id_diff(f, 1, 0xFFFFFFFF), -2);
}

TEST(OusterCrc, CheckValueAndStreamRule) {
  const std::string check = "123456789";
  EXPECT_EQ(crc64(reinterpret_cast<const uint8_t*>(check.data()), check.size()), 0x995DC9BBDF1939FAull);
  EXPECT_TRUE(stream_carries_crc(3, HeaderType::STANDARD, false));
  EXPECT_FALSE(stream_carries_crc(2, HeaderType::STANDARD, false));
  EXPECT_FALSE(stream_carries_crc(3, HeaderType::FUSA, false));
  EXPECT_FALSE(stream_carries_crc(3, HeaderType::STANDARD, true));

  io::Bytes p(64, 7);
  std::fill(p.end() - 8, p.end(), 0);
  EXPECT_TRUE(packet_crc_ok(p.data(), p.size())) << "placeholder 0 accepted";
  const uint64_t placeholder = 0xDEADBEEF0000C0DEull;
  std::memcpy(p.data() + 56, &placeholder, 8);
  EXPECT_TRUE(packet_crc_ok(p.data(), p.size()));
  const uint64_t right = crc64(p.data(), 56), wrong = right ^ 1;
  std::memcpy(p.data() + 56, &right, 8);
  EXPECT_TRUE(packet_crc_ok(p.data(), p.size()));
  std::memcpy(p.data() + 56, &wrong, 8);
  EXPECT_FALSE(packet_crc_ok(p.data(), p.size()));
}

TEST(OusterPackets, BadDatagramsAreCountedPerReason) {
  auto d = datagrams(kLbPcap);
  const SensorInfo info = meta(kLbMeta);
  const std::vector<size_t> lidar = of_size(d, 8448);
  d[lidar[1]].payload.resize(8000);  // truncated
  d[lidar[2]].payload.push_back(0);  // oversized
  d[lidar[3]].payload[0] = 2;        // an IMU packet type on the lidar port
  d[lidar[4]].payload[4] ^= 1;       // init_id
  d[lidar[5]].payload[8] ^= 1;       // serial
  d[lidar[6]].payload[100] ^= 1;     // firmware 2.3: no CRC to break
  d[first_of_size(d, 48)].payload.resize(40);
  d.push_back(d[lidar[0]]);
  d.back().dst_port = 9999;                      // neither port
  const auto r = test::decode_datagrams(info, d);
  const auto& s = r.stats;
  EXPECT_EQ(s.lidar_rejects[size_t(Reject::truncated)], 1u);
  EXPECT_EQ(s.lidar_rejects[size_t(Reject::oversized)], 1u);
  EXPECT_EQ(s.lidar_rejects[size_t(Reject::wrong_packet_type)], 1u);
  EXPECT_EQ(s.lidar_rejects[size_t(Reject::wrong_init_id)], 1u);
  EXPECT_EQ(s.lidar_rejects[size_t(Reject::wrong_serial)], 1u);
  EXPECT_EQ(s.lidar_rejects[size_t(Reject::bad_crc)], 0u);
  EXPECT_EQ(s.imu_rejects[size_t(Reject::truncated)], 1u);
  EXPECT_EQ(s.other_port, 1u);
  EXPECT_EQ(s.lidar_packets, 192u - 5u);
  EXPECT_EQ(s.imu_packets, 29u);
  ASSERT_EQ(r.frames.size(), 3u);
  EXPECT_FALSE(r.frames[0].complete);
  EXPECT_EQ(test::valid_columns(r.frames[0]), 1024 - 5 * 16);
}

TEST(OusterPackets, BadCrcOfAFirmware3PacketIsCounted) {
  auto d = datagrams("crc_test.pcap");
  d[of_size(d, 8448).at(3)].payload[500] ^= 0x40;
  const auto r = test::decode_datagrams(meta("crc_test.json"), d);
  EXPECT_EQ(r.stats.lidar_rejects[size_t(Reject::bad_crc)], 1u);
  EXPECT_EQ(r.stats.lidar_packets, 33u);
  ASSERT_EQ(r.frames.size(), 2u);
  EXPECT_FALSE(r.frames[0].complete);
  EXPECT_EQ(test::valid_columns(r.frames[0]), 512 - 16);
}

TEST(OusterPackets, PacketsOfAnotherProfile) {
  const auto d = datagrams(kLbPcap);
  SensorInfo single = meta(kLbMeta);
  single.format.lidar_profile = LidarProfile::RNG19_RFL8_SIG16_NIR16;  // 24832 B expected, 8448 B arrive
  const auto a = test::decode_datagrams(single, d);
  EXPECT_EQ(a.stats.lidar_rejects[size_t(Reject::truncated)], 192u);
  EXPECT_TRUE(a.frames.empty());
  EXPECT_EQ(a.imu.size(), 30u);
  // OS-0-32-U1 dual packets are 8448 B too: the size passes, the init_id does not.
  const auto b = test::decode_datagrams(meta("OS-0-32-U1_v2.2.0_1024x10.json"), d);
  EXPECT_EQ(b.stats.lidar_rejects[size_t(Reject::wrong_init_id)], 192u);
  EXPECT_TRUE(b.frames.empty());
}

TEST(OusterPackets, GarbageNeverCrashes) {
  SensorInfo info = meta(kLbMeta);
  info.init_id = 0;  // let random headers through to the frame assembler
  info.serial = 0;
  std::mt19937 rng(7);
  std::vector<io::Datagram> d;
  for (int i = 0; i < 600; ++i) {
    io::Datagram g;
    g.dst_port = i % 3 ? 7502 : 7503;
    const size_t size = i % 2 ? (g.dst_port == 7502 ? 8448 : 48) : rng() % 9000;
    g.payload.resize(size);
    for (auto& b : g.payload) b = uint8_t(rng());
    if (size == 8448) g.payload[0] = 1, g.payload[1] = 0;  // a lidar packet type, everything else random
    d.push_back(std::move(g));
  }
  const auto r = test::decode_datagrams(info, d);
  EXPECT_GT(r.stats.lidar_packets, 0u);
  EXPECT_GT(r.stats.lidar_rejects[size_t(Reject::truncated)] + r.stats.lidar_rejects[size_t(Reject::oversized)], 0u);
  for (const auto& f : r.frames) EXPECT_EQ(f.range.size(), size_t(f.width) * size_t(f.height));
}

TEST(OusterImu, LegacySamplesConvertInFloat32) {
  io::Bytes p(48, 0);
  const uint64_t gyro_ts = 123456789;
  const float g = 1.0f, deg = 180.0f, small = 0.3f;
  std::memcpy(p.data() + 16, &gyro_ts, 8);
  std::memcpy(p.data() + 24, &g, 4);
  std::memcpy(p.data() + 32, &small, 4);
  std::memcpy(p.data() + 36, &deg, 4);
  PacketFormat f;
  f.imu_profile = ImuProfile::LEGACY;
  std::vector<ImuSample> out;
  parse_imu_samples(f, p.data(), out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].timestamp, gyro_ts);
  EXPECT_EQ(out[0].accel.x(), double(9.80665f));
  EXPECT_EQ(out[0].accel.z(), double(0.3f * 9.80665f));
  EXPECT_EQ(out[0].gyro.x(), double(180.0f * float(M_PI / 180.0)));
}

TEST(OusterImu, Accel32RecordsWithInvalidStatusAreSkipped) {
  const SensorInfo info = meta("imu_zm_no_lidar_0.json");
  const PacketFormat f = make_packet_format(info);
  auto d = datagrams("imu_zm_no_lidar.pcap");
  const size_t imu = first_of_size(d, 452);
  std::vector<ImuSample> all;
  parse_imu_samples(f, d[imu].payload.data(), all);
  ASSERT_EQ(all.size(), 8u);
  d[imu].payload[132 + 2 * 36 + 10] &= 0xFE;  // record 2 invalid
  std::vector<ImuSample> some;
  parse_imu_samples(f, d[imu].payload.data(), some);
  ASSERT_EQ(some.size(), 7u);
  EXPECT_EQ(some[2].timestamp, all[3].timestamp);
  EXPECT_EQ(validate_imu_packet(f, info, d[imu].payload.data(), d[imu].payload.size()), Reject::bad_crc);
}

}  // namespace
