// Metadata rules of docs/ouster.md: every real file parses, every malformed one fails naming its field.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include <nlohmann/json.hpp>

#include "io/error.hpp"
#include "ouster/metadata.hpp"
#include "ouster/packet_format.hpp"
#include "shared_data.hpp"

using namespace hisc;
using namespace hisc::ouster;

namespace {

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

std::vector<std::string> json_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".json") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

using Json = nlohmann::json;

// The error of parsing `text`, or "" when it parses.
std::string error_of(const std::string& text) {
  try {
    parse_metadata(text, "x.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
std::string error_of(const Json& j) { return error_of(j.dump()); }
SensorInfo parse(const Json& j) { return parse_metadata(j.dump(), "x.json"); }

Json lb_n3() { return Json::parse(slurp(test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10.json")); }  // legacy flat
Json crc() { return Json::parse(slurp(test::ouster_pcaps() + "crc_test.json")); }                  // nested

TEST(OusterMetadata, EveryRealFileParses) {
  std::vector<std::string> files = json_files(test::ouster_metadata());
  for (const auto& f : json_files(test::ouster_pcaps())) files.push_back(f);
  ASSERT_GE(files.size(), 20u);
  for (const auto& path : files) {
    SCOPED_TRACE(path);
    const SensorInfo info = load_metadata(path);
    EXPECT_GT(info.format.columns_per_frame, 0);
    EXPECT_EQ(int(info.beam_altitude_angles.size()), info.format.pixels_per_column);
    EXPECT_EQ(int(info.format.pixel_shift_by_row.size()), info.format.pixels_per_column);
    EXPECT_LE(lidar_packet_size(info.format), 65535u);
    EXPECT_FALSE(info.json_text.empty());
  }
}

TEST(OusterMetadata, EveryMalformedFileFailsNamingItsField) {
  const std::string dir = test::ouster_metadata() + "malformed/";
  const std::vector<std::pair<std::string, std::string>> expected = {
      {"complete_but_all_zeros_legacy.json", ": beam_altitude_angles: all zero"},
      {"garbled_legacy_and_nonlegacy.json", ": sensor_info: missing"},
      {"incomplete_data_format_legacy.json", ": data_format.columns_per_frame: missing"},
      {"incomplete_data_format_nonlegacy.json", ": lidar_data_format.pixels_per_column: missing"},
      {"incomplete_no_calref_nonlegacy.json", ": calibration_status: missing"},
      {"incomplete_no_sensor_info_nonlegacy.json", ": sensor_info: missing"},
      {"incorrect_nbeam_angles_legacy_113.json", ": beam_altitude_angles: has 63 numbers, pixels_per_column needs 16"},
      {"legacy_with_calibration_status.json", ": sensor_info: missing"},
  };
  ASSERT_EQ(json_files(dir).size(), expected.size());
  for (const auto& [file, what] : expected) {
    try {
      load_metadata(dir + file);
      ADD_FAILURE() << file << " was accepted";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.find(dir + file + what), 0u) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  }
}

TEST(OusterMetadata, KeepsTheFieldsTheDecoderNeeds) {
  const SensorInfo lb = load_metadata(test::ouster_pcaps() + "OS-1-128_v2.3.0_1024x10.json");  // legacy flat
  EXPECT_EQ(lb.serial, 122201000998u);
  EXPECT_EQ(lb.init_id, 7109750u);
  EXPECT_EQ(lb.prod_line, "OS-1-128");
  EXPECT_EQ(lb.firmware.major, 2);
  EXPECT_EQ(lb.firmware.minor, 3);
  EXPECT_EQ(lb.lidar_mode, "1024x10");
  EXPECT_EQ(lb.fps, 10);
  EXPECT_EQ(lb.udp_port_lidar, 7502);
  EXPECT_EQ(lb.udp_port_imu, 7503);
  EXPECT_EQ(lb.format.lidar_profile, LidarProfile::RNG15_RFL8_NIR8);
  EXPECT_EQ(lb.format.columns_per_frame, 1024);
  EXPECT_EQ(lb.format.pixels_per_column, 128);

  const SensorInfo crc = load_metadata(test::ouster_pcaps() + "crc_test.json");  // nested, firmware 3.2
  EXPECT_EQ(crc.firmware.major, 3);
  EXPECT_EQ(crc.firmware.minor, 2);
  EXPECT_EQ(crc.format.column_window.last, 511);
  EXPECT_TRUE(make_packet_format(crc).lidar_crc);
  EXPECT_FALSE(make_packet_format(lb).lidar_crc);

  const SensorInfo old = load_metadata(test::ouster_pcaps() + "OS-1-32-G_v2.1.1_1024x10.json");
  EXPECT_FALSE(old.udp_port_lidar);  // absent, not 0: datagrams are told apart by size
  EXPECT_EQ(old.firmware.major, 2);
  EXPECT_EQ(old.init_id, 0u);

  const SensorInfo v112 = load_metadata(test::ouster_metadata() + "1_12_os1-991913000010-64.json");
  EXPECT_EQ(v112.udp_port_lidar, 60823);  // data format from lidar_mode and prod_line
  EXPECT_EQ(v112.format.pixels_per_column, 64);
  EXPECT_EQ(v112.format.columns_per_packet, 16);
  EXPECT_EQ(v112.format.pixel_shift_by_row[0], 18);
  EXPECT_EQ(v112.format.pixel_shift_by_row[3], 0);

  const SensorInfo windowed = load_metadata(test::ouster_metadata() + "2_5_0_os-992146000760-128.json");
  EXPECT_EQ(windowed.format.column_window.first, 912);
  EXPECT_EQ(windowed.format.column_window.last, 1022);

  const SensorInfo fusa = load_metadata(test::ouster_pcaps() + "OS-1-128_767798045_1024x10_20230712_120049.json");
  EXPECT_EQ(fusa.format.header_type, HeaderType::FUSA);
  EXPECT_EQ(fusa.firmware.major, 3);
  EXPECT_EQ(lidar_packet_size(fusa.format), 16640u);
  EXPECT_FALSE(make_packet_format(fusa).lidar_crc);  // FUSA header: no CRC

  const SensorInfo zm = load_metadata(test::ouster_pcaps() + "imu_zm_no_lidar_0.json");
  EXPECT_EQ(zm.format.lidar_profile, LidarProfile::OFF);  // udp_port_lidar 0
  EXPECT_EQ(zm.format.imu_profile, ImuProfile::ACCEL32_GYRO32_NMEA);
  EXPECT_EQ(zm.format.imu_measurements_per_packet, 8);
  EXPECT_EQ(imu_packet_size(zm.format), 452u);
}

TEST(OusterMetadata, Defaults) {
  Json j = lb_n3();
  j.erase("lidar_origin_to_beam_origin_mm");
  j.erase("lidar_to_sensor_transform");
  const SensorInfo info = parse(j);
  EXPECT_DOUBLE_EQ(info.lidar_origin_to_beam_origin_mm, 15.806);  // OS-1
  EXPECT_DOUBLE_EQ(info.beam_to_lidar_transform(0, 3), 15.806);
  EXPECT_DOUBLE_EQ(info.lidar_to_sensor_transform(0, 0), -1.0);
  EXPECT_DOUBLE_EQ(info.lidar_to_sensor_transform(2, 3), 36.18);
  EXPECT_EQ(info.format.header_type, HeaderType::STANDARD);

  // Without beam_to_lidar_transform the file's lidar_origin_to_beam_origin_mm goes into it.
  Json c = crc();
  c["beam_intrinsics"].erase("beam_to_lidar_transform");
  const SensorInfo nested = parse(c);
  EXPECT_DOUBLE_EQ(nested.beam_to_lidar_transform(0, 3), 27.116);
  c["sensor_info"].erase("prod_sn");
  c["sensor_info"].erase("initialization_id");
  EXPECT_EQ(parse(c).serial, 0u);
  EXPECT_EQ(parse(c).init_id, 0u);
  c["sensor_info"]["prod_sn"] = "12ab";  // read like strtoull
  EXPECT_EQ(parse(c).serial, 12u);

  Json fusa = crc();
  fusa["lidar_data_format"]["udp_profile_lidar"] = "FUSA_RNG15_RFL8_NIR8_DUAL";
  EXPECT_EQ(parse(fusa).format.header_type, HeaderType::FUSA);
  fusa["lidar_data_format"]["header_type"] = "STANDARD";
  EXPECT_EQ(parse(fusa).format.header_type, HeaderType::STANDARD);
}

TEST(OusterMetadata, ProfileOffWhenNoLidarDestination) {
  Json j = crc();
  j["config_params"]["udp_dest"] = "";
  EXPECT_EQ(parse(j).format.lidar_profile, LidarProfile::OFF);
  j = crc();
  j["config_params"]["udp_port_lidar"] = 0;
  EXPECT_EQ(parse(j).format.lidar_profile, LidarProfile::OFF);
  EXPECT_EQ(parse(j).udp_port_lidar, 0);
  j["config_params"].erase("udp_port_lidar");
  j["config_params"].erase("udp_dest");
  EXPECT_EQ(parse(j).format.lidar_profile, LidarProfile::RNG15_RFL8_NIR8);  // absent keys do not count
  EXPECT_FALSE(parse(j).udp_port_lidar);
}

TEST(OusterMetadata, ErrorsNameTheField) {
  auto with = [](const char* section, const char* key, const Json& value) {
    Json j = crc();
    if (value.is_null()) j[section].erase(key);
    else j[section][key] = value;
    return error_of(j);
  };
  EXPECT_EQ(with("lidar_data_format", "udp_profile_lidar", "RNG99"),
            "x.json: lidar_data_format.udp_profile_lidar: unknown profile 'RNG99'");
  EXPECT_EQ(with("lidar_data_format", "udp_profile_imu", "FAST"),
            "x.json: lidar_data_format.udp_profile_imu: unknown profile 'FAST'");
  EXPECT_EQ(with("lidar_data_format", "header_type", "BIG"),
            "x.json: lidar_data_format.header_type: unknown header type 'BIG'");
  EXPECT_EQ(with("lidar_data_format", "columns_per_packet", nullptr),
            "x.json: lidar_data_format.columns_per_packet: missing");
  EXPECT_EQ(with("lidar_data_format", "pixel_shift_by_row", nullptr),
            "x.json: lidar_data_format.pixel_shift_by_row: missing");
  EXPECT_EQ(with("lidar_data_format", "columns_per_frame", "512"),
            "x.json: lidar_data_format.columns_per_frame: not an integer");
  EXPECT_EQ(with("lidar_data_format", "columns_per_packet", 0),
            "x.json: lidar_data_format.columns_per_packet: must be positive, is 0");
  EXPECT_EQ(with("lidar_data_format", "column_window", Json::array({0, 1, 2})),
            "x.json: lidar_data_format.column_window: needs 2 column indices, has 3");
  EXPECT_EQ(with("lidar_data_format", "column_window", Json::array({0, 512})).find(
                "x.json: lidar_data_format.column_window: column 512"),
            0u);
  EXPECT_EQ(with("beam_intrinsics", "beam_azimuth_angles", nullptr),
            "x.json: beam_intrinsics.beam_azimuth_angles: missing");
  EXPECT_EQ(with("beam_intrinsics", "beam_azimuth_angles", Json::array({1, "a"})),
            "x.json: beam_intrinsics.beam_azimuth_angles: not a list of numbers");
  EXPECT_EQ(with("config_params", "udp_port_imu", 70000), "x.json: config_params.udp_port_imu: not a UDP port: 70000");
  EXPECT_EQ(with("sensor_info", "initialization_id", 1 << 25),
            "x.json: sensor_info.initialization_id: does not fit the 24 bits of a packet header");

  Json missing = crc();
  missing.erase("config_params");
  EXPECT_EQ(error_of(missing),
            "x.json: config_params: missing (the nested form needs all 7 sections, this file has 6)");
  Json flat = lb_n3();
  flat["lidar_to_sensor_transform"].push_back(1);
  EXPECT_EQ(error_of(flat), "x.json: lidar_to_sensor_transform: needs 16 numbers (4x4 row-major), has 17");
  flat = lb_n3();
  flat["data_format"]["pixels_per_column"] = 256;
  flat["data_format"]["columns_per_packet"] = 64;
  flat["data_format"]["pixel_shift_by_row"] = std::vector<int>(256, 0);
  flat["beam_altitude_angles"] = std::vector<double>(256, 1.0);
  flat["beam_azimuth_angles"] = std::vector<double>(256, 1.0);
  EXPECT_EQ(error_of(flat), "x.json: data_format: lidar packets of 66368 bytes exceed the 65535 a UDP datagram holds");
  flat["data_format"]["pixels_per_column"] = 1100;
  EXPECT_EQ(error_of(flat), "x.json: data_format.pixels_per_column: 1100 is more than any sensor has (256)");
  EXPECT_EQ(error_of(std::string("{\"a\": ")), "x.json: (document): not valid JSON (at byte 7)");
  EXPECT_EQ(error_of(std::string("[1, 2]")), "x.json: (document): not a JSON object");
}

TEST(OusterMetadata, DataFormatFromLidarModeNeedsAModeAndABeamCount) {
  Json j = lb_n3();
  j.erase("data_format");
  EXPECT_EQ(parse(j).format.pixels_per_column, 128);
  EXPECT_EQ(parse(j).format.pixel_shift_by_row[64], 0);  // the default pattern covers 64 beams
  j["lidar_mode"] = "999x1";
  EXPECT_EQ(error_of(j), "x.json: lidar_mode: unknown mode '999x1'");
  j["lidar_mode"] = "1024x10";
  j["prod_line"] = "OS-1";
  EXPECT_EQ(error_of(j), "x.json: prod_line: no beam count in 'OS-1' (needed because the data format is not given)");
  j.erase("lidar_mode");
  EXPECT_EQ(error_of(j), "x.json: lidar_mode: missing (needed because the data format is not given)");
}

}  // namespace
