#pragma once
// The capture section of the rig file (common/config/rig.json), with the contract's defaults for absent keys.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace hisc::capture {

struct Performer {
  std::string name;
  int avatar_index = 0;
};

struct OusterConfig {
  std::string host;           // "" = do not talk to the sensor
  std::string http_url;       // "" = http://HOST; --ouster-http points it at an emulator
  bool configure = true;
  double http_timeout_s = 2.0;
  int http_retries = 3;
  std::string metadata_file;  // "" = fetch it from the sensor; relative paths start at the rig's folder
  int lidar_port = 7502, imu_port = 7503;
  std::string udp_dest = "auto";
  std::string udp_profile_lidar = "RNG19_RFL8_SIG16_NIR16", udp_profile_imu = "LEGACY";
};

struct HttpConfig {
  std::string bind = "0.0.0.0";
  int port = 8080;  // 0 = no HTTP API
  std::string pairing_token = "change-me";
  int64_t max_request_bytes = 65536;
  std::string static_dir;  // "" = the installed or source web folder
};

struct ButtonConfig {
  std::string device;  // "" = no button
  std::string key = "KEY_ENTER";
};

struct CaptureConfig {
  std::string rig_path;
  nlohmann::json rig;  // the whole rig file, for the manifest
  std::string lidar_mode = "1024x20";
  std::vector<Performer> performers;
  OusterConfig ouster;
  int pnstudio_port = 7012;
  std::string pnstudio_form = "auto";
  std::string bind_address = "0.0.0.0";
  std::string output_dir = "/var/lib/hisc/captures";
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0";  // "" = publish nothing
  int64_t rotate_bytes = 2000000000;
  double rotate_seconds = 300;
  int64_t min_free_bytes = 2000000000;
  double flush_interval_s = 0.5;
  double metadata_repeat_s = 10;
  int socket_buffer_bytes = 16777216;
  double stream_timeout_s = 1.0;
  std::string control_socket = "/run/hisc/capture.sock";  // "" = none
  HttpConfig http;
  ButtonConfig button;
  bool live_odometry = true;  // odometry, live sync jumps and the phone's map; off = logging only
  double lidar_tilt_down_deg = 45.0;  // lidar_mount.tilt_down_deg: the axis of the live odometry's body mask
};

// Throws hisc::Error `RIG: capture.KEY: what is wrong`.
CaptureConfig parse_rig(const nlohmann::json& rig, const std::string& path);
CaptureConfig load_rig(const std::string& path);

// The performer of an avatar index, or null.
const Performer* performer_of(const CaptureConfig& config, int64_t avatar_index);

}  // namespace hisc::capture
