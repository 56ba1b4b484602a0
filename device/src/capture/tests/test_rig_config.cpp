#include <gtest/gtest.h>

#include "capture/rig_config.hpp"
#include "io/error.hpp"
#include "test_util.hpp"

namespace hisc::capture {
namespace {

using Json = nlohmann::json;

std::string error_of(const Json& rig) {
  try {
    parse_rig(rig, "rig.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(RigConfig, DefaultRigFileParsesToTheContractValues) {
  const CaptureConfig c = load_rig(test::repo("common/config/rig.json"));
  EXPECT_EQ(c.lidar_mode, "1024x20");
  ASSERT_EQ(c.performers.size(), 2u);
  EXPECT_EQ(c.performers[1].name, "second");
  EXPECT_EQ(c.ouster.lidar_port, 7502);
  EXPECT_EQ(c.ouster.imu_port, 7503);
  EXPECT_EQ(c.pnstudio_port, 7012);
  EXPECT_EQ(c.ouster.udp_dest, "auto");
  EXPECT_TRUE(c.ouster.metadata_file.empty());
  EXPECT_EQ(c.rotate_bytes, 2000000000);
  EXPECT_EQ(c.http.pairing_token, "change-me");
  EXPECT_EQ(c.button.key, "KEY_ENTER");
  EXPECT_EQ(c.control_socket, "/run/hisc/capture.sock");
  EXPECT_EQ(performer_of(c, 1)->name, "second");
  EXPECT_EQ(performer_of(c, 7), nullptr);
  EXPECT_EQ(c.lidar_tilt_down_deg, 45.0);
}

TEST(RigConfig, TheMountTiltIsReadForTheLiveBodyMask) {
  EXPECT_EQ(parse_rig(Json{{"lidar_mount", {{"tilt_down_deg", 30.0}}}}, "rig.json").lidar_tilt_down_deg, 30.0);
  EXPECT_NE(error_of(Json{{"lidar_mount", {{"tilt_down_deg", 95.0}}}}).find("tilt_down_deg"), std::string::npos);
  EXPECT_NE(error_of(Json{{"lidar_mount", {{"tilt_down_deg", "steep"}}}}).find("rig.json"), std::string::npos);
}

TEST(RigConfig, AbsentCaptureSectionGivesTheDefaults) {
  const CaptureConfig c = parse_rig(Json::object(), "rig.json");
  EXPECT_EQ(c.lcm_url, "udpm://239.255.76.67:7667?ttl=0");
  EXPECT_EQ(c.performers.size(), 2u);
  EXPECT_DOUBLE_EQ(c.flush_interval_s, 0.5);
}

TEST(RigConfig, RelativeMetadataFileStartsAtTheRigFolder) {
  const Json rig = {{"capture", {{"ouster", {{"metadata_file", "ouster.json"}}}}}};
  EXPECT_EQ(parse_rig(rig, "/etc/hisc/rig.json").ouster.metadata_file, "/etc/hisc/ouster.json");
}

TEST(RigConfig, ErrorsNameTheFileAndTheKey) {
  EXPECT_EQ(error_of({{"capture", {{"rotate_bytes", "big"}}}}), "rig.json: capture.rotate_bytes: not an integer");
  EXPECT_EQ(error_of({{"capture", {{"ouster", {{"lidar_port", 70000}}}}}}),
            "rig.json: capture.ouster.lidar_port: 70000 is outside 1..65535");
  EXPECT_EQ(error_of({{"capture", {{"http", {{"pairing_token", ""}}}}}}),
            "rig.json: capture.http.pairing_token: must not be empty");
  EXPECT_EQ(error_of({{"capture", {{"flush_interval_s", 2.0}}}}),
            "rig.json: capture.flush_interval_s: must be at most 1 (data reaches the disk every second)");
  EXPECT_EQ(error_of({{"capture", {{"ouster", {{"configure", "yes"}}}}}}),
            "rig.json: capture.ouster.configure: not true or false");
  EXPECT_EQ(error_of({{"capture", {{"pnstudio", {{"form", "xml"}}}}}}),
            "rig.json: capture.pnstudio.form: \"xml\" is not auto, binary or string");
  EXPECT_EQ(error_of({{"capture", 3}}), "rig.json: capture: not an object");
  EXPECT_EQ(error_of({{"capture", {{"output_dir", nullptr}}}}), "rig.json: capture.output_dir: must not be null");
  EXPECT_EQ(error_of(Json::array()), "rig.json: not a JSON object");
}

TEST(RigConfig, PerformersMustBeDistinct) {
  EXPECT_EQ(error_of({{"performers", {{{"name", "a"}, {"avatar_index", 0}}, {{"name", "a"}, {"avatar_index", 1}}}}}),
            "rig.json: performers[1].name: \"a\" twice");
  EXPECT_EQ(error_of({{"performers", {{{"name", "a"}, {"avatar_index", 0}}, {{"name", "b"}, {"avatar_index", 0}}}}}),
            "rig.json: performers[1].avatar_index: 0 twice");
  EXPECT_EQ(error_of({{"performers", {{{"avatar_index", 0}}}}}), "rig.json: performers[0].name: missing or empty");
}

TEST(RigConfig, UnreadableFilesSayWhy) {
  const std::string dir = test::scratch("rig");
  test::write_text(dir + "bad.json", "{\"capture\": ");
  try {
    load_rig(dir + "bad.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(dir + "bad.json: not valid JSON", 0), 0u) << e.what();
  }
  EXPECT_THROW(load_rig(dir + "missing.json"), Error);
}

}  // namespace
}  // namespace hisc::capture
