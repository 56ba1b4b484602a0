// Cross-language LCM round trip: builds the messages of common/vectors/lcm/messages.json,
// writes them to an LCM log (`write`), or reads a log written by Python and checks every field (`check`).
#include <cstdio>
#include <fstream>
#include <iostream>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hiscmsg/capture_status_t.hpp"
#include "hiscmsg/mocap_datagram_t.hpp"
#include "hiscmsg/odometry_pose_t.hpp"
#include "hiscmsg/raw_packet_t.hpp"
#include "hiscmsg/sensor_metadata_t.hpp"
#include "hiscmsg/sync_event_t.hpp"

using nlohmann::json;

namespace {

std::vector<uint8_t> from_hex(const std::string& hex) {
  std::vector<uint8_t> out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) out.push_back(uint8_t(std::stoi(hex.substr(i, 2), nullptr, 16)));
  return out;
}

template <typename T, size_t N>
void fill(T (&dst)[N], const json& j) {
  for (size_t i = 0; i < N; ++i) dst[i] = j.at(i).get<T>();
}

// Builds the message of a vector entry and returns its encoded bytes.
std::vector<uint8_t> encode(const std::string& type, const json& f) {
  auto bytes_of = [](const auto& msg) {
    std::vector<uint8_t> buf(msg.getEncodedSize());
    msg.encode(buf.data(), 0, int(buf.size()));
    return buf;
  };
  if (type == "raw_packet_t") {
    hiscmsg::raw_packet_t m;
    m.host_mono_ns = f["host_mono_ns"]; m.host_real_ns = f["host_real_ns"]; m.seq = f["seq"];
    m.port = f["port"]; m.source = f["source"]; m.data = from_hex(f["data"]); m.nbytes = int(m.data.size());
    return bytes_of(m);
  }
  if (type == "sensor_metadata_t") {
    hiscmsg::sensor_metadata_t m;
    m.host_mono_ns = f["host_mono_ns"]; m.host_real_ns = f["host_real_ns"]; m.sensor = f["sensor"];
    m.serial = f["serial"]; m.init_id = f["init_id"]; m.json = f["json"];
    return bytes_of(m);
  }
  if (type == "mocap_datagram_t") {
    hiscmsg::mocap_datagram_t m;
    m.host_mono_ns = f["host_mono_ns"]; m.host_real_ns = f["host_real_ns"]; m.seq = f["seq"]; m.port = f["port"];
    m.source = f["source"]; m.avatar_index = f["avatar_index"]; m.avatar_name = f["avatar_name"];
    m.frame_index = f["frame_index"]; m.data = from_hex(f["data"]); m.nbytes = int(m.data.size());
    return bytes_of(m);
  }
  if (type == "odometry_pose_t") {
    hiscmsg::odometry_pose_t m;
    m.host_mono_ns = f["host_mono_ns"]; m.sensor_time_ns = f["sensor_time_ns"]; m.frame_id = f["frame_id"];
    fill(m.position, f["position"]); fill(m.orientation, f["orientation"]); fill(m.velocity, f["velocity"]);
    m.processing_ms = f["processing_ms"]; m.num_points = f["num_points"]; m.fitness = f["fitness"];
    m.state = f["state"].get<int8_t>(); m.skipped_scans = f["skipped_scans"];
    return bytes_of(m);
  }
  if (type == "sync_event_t") {
    hiscmsg::sync_event_t m;
    m.host_mono_ns = f["host_mono_ns"]; m.stream = f["stream"]; m.kind = f["kind"].get<int8_t>();
    m.peak_time_ns = f["peak_time_ns"]; m.peak_height = f["peak_height"]; m.prominence = f["prominence"];
    m.fit_stderr_ns = f["fit_stderr_ns"];
    return bytes_of(m);
  }
  if (type == "capture_status_t") {
    hiscmsg::capture_status_t m;
    m.host_mono_ns = f["host_mono_ns"]; m.host_real_ns = f["host_real_ns"]; m.recording = f["recording"];
    m.session = f["session"]; m.elapsed_s = f["elapsed_s"]; m.free_bytes = f["free_bytes"];
    m.remaining_s = f["remaining_s"]; m.log_file = f["log_file"]; m.log_bytes = f["log_bytes"];
    m.num_streams = f["num_streams"];
    m.stream_name = f["stream_name"].get<std::vector<std::string>>();
    m.stream_rate_hz = f["stream_rate_hz"].get<std::vector<double>>();
    m.stream_count = f["stream_count"].get<std::vector<int64_t>>();
    m.stream_gaps = f["stream_gaps"].get<std::vector<int64_t>>();
    m.stream_drops = f["stream_drops"].get<std::vector<int64_t>>();
    m.stream_last_mono_ns = f["stream_last_mono_ns"].get<std::vector<int64_t>>();
    for (bool alive : f["stream_alive"]) m.stream_alive.push_back(alive);
    m.message = f["message"];
    return bytes_of(m);
  }
  throw std::runtime_error("unknown type in vectors: " + type);
}

// Decodes and re-encodes: the generated decoder must accept what the other language wrote.
bool decodes_back(const std::string& type, const uint8_t* data, int len) {
  auto round = [&](auto msg) {
    if (msg.decode(data, 0, len) != len) return false;
    std::vector<uint8_t> again(msg.getEncodedSize());
    msg.encode(again.data(), 0, int(again.size()));
    return again.size() == size_t(len) && std::equal(again.begin(), again.end(), data);
  };
  if (type == "raw_packet_t") return round(hiscmsg::raw_packet_t{});
  if (type == "sensor_metadata_t") return round(hiscmsg::sensor_metadata_t{});
  if (type == "mocap_datagram_t") return round(hiscmsg::mocap_datagram_t{});
  if (type == "odometry_pose_t") return round(hiscmsg::odometry_pose_t{});
  if (type == "sync_event_t") return round(hiscmsg::sync_event_t{});
  if (type == "capture_status_t") return round(hiscmsg::capture_status_t{});
  return false;
}

json load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot be read");
  return json::parse(in);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4 || (std::string(argv[1]) != "write" && std::string(argv[1]) != "check")) {
    std::cerr << "usage: " << argv[0] << " write|check VECTORS_JSON LOG\n";
    return 2;
  }
  const std::string mode = argv[1];
  const json vectors = load(argv[2]);
  const auto& messages = vectors.at("messages");
  if (mode == "write") {
    lcm::LogFile log(argv[3], "w");
    if (!log.good()) { std::cerr << argv[3] << ": cannot be written\n"; return 1; }
    int64_t t = 1000;
    for (const auto& m : messages) {
      auto bytes = encode(m["type"], m["fields"]);
      lcm::LogEvent ev;
      ev.eventnum = 0; ev.timestamp = t++; ev.channel = m["channel"];
      ev.datalen = int32_t(bytes.size()); ev.data = bytes.data();
      if (log.writeEvent(&ev) != 0) { std::cerr << argv[3] << ": write failed\n"; return 1; }
    }
    return 0;
  }
  // check: the log written by the other language must hold the same bytes C++ would encode.
  lcm::LogFile log(argv[3], "r");
  if (!log.good()) { std::cerr << argv[3] << ": cannot be read\n"; return 1; }
  int failures = 0;
  size_t i = 0;
  for (const lcm::LogEvent* ev = log.readNextEvent(); ev; ev = log.readNextEvent(), ++i) {
    if (i >= messages.size()) { std::cerr << "extra event on " << ev->channel << "\n"; ++failures; break; }
    const auto& m = messages[i];
    const auto want = encode(m["type"], m["fields"]);
    const auto* got = static_cast<const uint8_t*>(ev->data);
    if (ev->channel != m["channel"].get<std::string>() || size_t(ev->datalen) != want.size() ||
        !std::equal(want.begin(), want.end(), got)) {
      std::cerr << "message " << i << " (" << m["type"].get<std::string>() << ") differs\n";
      ++failures;
      continue;
    }
    if (!decodes_back(m["type"], got, ev->datalen)) {
      std::cerr << "message " << i << " does not decode\n";
      ++failures;
      continue;
    }
    std::printf("ok %s\n", m["type"].get<std::string>().c_str());
  }
  if (i != messages.size()) { std::cerr << "read " << i << " of " << messages.size() << " messages\n"; ++failures; }
  return failures ? 1 : 0;
}
