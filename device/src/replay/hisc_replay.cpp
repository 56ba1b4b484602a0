// hisc-replay: sends a recording to UDP with its recorded timing, for tests, benchmarks and rehearsals: a pcap's
// lidar and IMU datagrams and BVH files as PN Studio binary broadcasts, or every sensor datagram of a capture log.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "io/error.hpp"
#include "replay/bvh_source.hpp"
#include "replay/log_source.hpp"
#include "replay/pacer.hpp"
#include "replay/pcap_source.hpp"

using namespace hisc;
using namespace hisc::replay;

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

// Avatar index of each performer name in the rig file's "performers" list.
std::map<std::string, uint32_t> rig_performers(const std::string& path) {
  std::map<std::string, uint32_t> out;
  if (path.empty()) return out;
  std::ifstream f(path);
  if (!f) throw file_error(path, "cannot be read");
  const auto rig = nlohmann::json::parse(f, nullptr, false);
  if (rig.is_discarded()) throw file_error(path, "is not JSON");
  if (!rig.contains("performers")) return out;
  for (const auto& p : rig["performers"]) {
    if (!p.contains("name") || !p.contains("avatar_index"))
      throw file_error(path, "every entry of 'performers' needs 'name' and 'avatar_index'");
    out[p["name"].get<std::string>()] = p["avatar_index"].get<uint32_t>();
  }
  return out;
}

void print_progress(const PaceStats& s, bool final_line) {
  std::fprintf(stderr, "\rhisc-replay: %7.1f s wall, %7.1f s of recording  lidar %llu  imu %llu  mocap %llu  "
                       "late max %.2f ms  loops %d%s",
               s.wall_s, s.recording_s, (unsigned long long)s.sent[0], (unsigned long long)s.sent[1],
               (unsigned long long)s.sent[2], s.max_late_ms, s.loops, final_line ? "\n" : "");
  std::fflush(stderr);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Sends a recording to UDP with its recorded timing (pcap timestamps, BVH frame time, or the log's host "
      "receive times), X times faster. Lidar and IMU datagrams of a pcap are told apart by their destination port; "
      "each BVH file becomes one performer's PN Studio binary broadcast (avatar index from --rig, else the order of "
      "--bvh; frame index = frame number). Prints one JSON line of what was sent at the end.",
      "hisc-replay"};
  std::string pcap, log, rig, host = "127.0.0.1";
  std::vector<std::string> bvh;
  Ports ports;
  uint16_t pcap_lidar_port = 7502, pcap_imu_port = 7503;
  PaceOptions pace_options;
  bool loop = false, quiet = false;
  std::vector<std::string> only;
  auto* pcap_opt = app.add_option("--pcap", pcap, "pcap or pcapng of the Ouster's lidar and IMU datagrams")
                       ->check(CLI::ExistingFile);
  auto* bvh_opt = app.add_option("--bvh", bvh, "NAME=FILE: a performer's BVH file, sent as PN Studio frames");
  app.add_option("--log", log, "a capture log (LCM): its OUSTER_LIDAR, OUSTER_IMU and MOCAP datagrams")
      ->check(CLI::ExistingFile)
      ->excludes(pcap_opt)
      ->excludes(bvh_opt);
  app.add_option("--rig", rig, "rig file whose 'performers' give each NAME its avatar index")
      ->check(CLI::ExistingFile);
  app.add_option("--host", host, "where to send")->capture_default_str();
  app.add_option("--lidar-port", ports.lidar, "UDP port of the lidar datagrams")->capture_default_str();
  app.add_option("--imu-port", ports.imu, "UDP port of the IMU datagrams")->capture_default_str();
  app.add_option("--pnstudio-port", ports.mocap, "UDP port of the PN Studio datagrams")->capture_default_str();
  app.add_option("--pcap-lidar-port", pcap_lidar_port, "destination port of the lidar datagrams in the pcap")
      ->capture_default_str();
  app.add_option("--pcap-imu-port", pcap_imu_port, "destination port of the IMU datagrams in the pcap")
      ->capture_default_str();
  app.add_option("--speed", pace_options.speed, "X times the recorded rate; 0 = as fast as possible")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--streams", only, "send only these streams (default all)")
      ->delimiter(',')
      ->check(CLI::IsMember({"lidar", "imu", "mocap"}));
  app.add_flag("--loop", loop, "start again at the end, all inputs together");
  app.add_option("--duration", pace_options.duration_s, "stop after this many seconds of wall time (0: no limit)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--quiet", quiet, "no progress line");
  CLI11_PARSE(app, argc, argv);

  try {
    if (pcap.empty() && bvh.empty() && log.empty()) throw Error("hisc-replay: give --pcap and/or --bvh, or --log");
    std::vector<std::unique_ptr<Source>> sources;
    if (!log.empty()) sources.push_back(std::make_unique<LogSource>(log));
    if (!pcap.empty()) sources.push_back(std::make_unique<PcapSource>(pcap, pcap_lidar_port, pcap_imu_port));
    const auto performers = rig_performers(rig);
    for (size_t i = 0; i < bvh.size(); ++i) {
      const size_t eq = bvh[i].find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == bvh[i].size())
        throw Error("hisc-replay: --bvh '" + bvh[i] + "' is not NAME=FILE");
      const std::string name = bvh[i].substr(0, eq), file = bvh[i].substr(eq + 1);
      const auto known = performers.find(name);
      if (!rig.empty() && known == performers.end())
        throw file_error(rig, "no performer named '" + name + "' (given by --bvh)");
      sources.push_back(std::make_unique<BvhSource>(file, known != performers.end() ? known->second : uint32_t(i), name));
    }

    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    std::array<bool, kStreams> wanted{only.empty(), only.empty(), only.empty()};
    for (const std::string& s : only) wanted[s == "lidar" ? 0 : s == "imu" ? 1 : 2] = true;
    Timeline timeline(std::move(sources), loop, wanted);
    UdpSender sender(host, ports);
    const bool show = !quiet && isatty(STDERR_FILENO);
    const PaceStats s = pace(timeline, sender, pace_options, g_stop,
                             show ? std::function<void(const PaceStats&)>([](const PaceStats& p) { print_progress(p, false); })
                                  : std::function<void(const PaceStats&)>());
    if (show) print_progress(s, true);
    const nlohmann::json summary = {
        {"sent", {{"lidar", s.sent[0]}, {"imu", s.sent[1]}, {"mocap", s.sent[2]}}},
        {"wall_s", s.wall_s}, {"recording_s", s.recording_s}, {"loops", s.loops}, {"batches", s.batches},
        {"max_late_ms", s.max_late_ms}, {"late_over_1ms", s.late_over_1ms}, {"speed", pace_options.speed}};
    std::cout << summary.dump() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
