// hisc-capture: the capture daemon (`run`) and its remote control (`start`, `stop`, `status`). docs/capture.md.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>
#include <optional>

#include "capture/button.hpp"
#include "capture/control_socket.hpp"
#include "capture/daemon.hpp"
#include "capture/http_api.hpp"
#include "capture/rig_config.hpp"
#include "io/error.hpp"

namespace {

using namespace hisc::capture;

struct Overrides {
  std::optional<std::string> output, metadata, control_socket, bind, lcm_url, button_device, ouster_http, static_dir;
  std::optional<int> http_port, lidar_port, imu_port, pnstudio_port;
  std::optional<int64_t> rotate_bytes, min_free_bytes;
  std::optional<double> rotate_seconds, stream_timeout_s;
  bool no_configure = false, record = false, no_odometry = false;
};

template <typename T>
void apply(const std::optional<T>& value, T& target) {
  if (value) target = *value;
}

void apply_overrides(const Overrides& o, CaptureConfig& c) {
  apply(o.output, c.output_dir);
  apply(o.metadata, c.ouster.metadata_file);
  apply(o.control_socket, c.control_socket);
  apply(o.bind, c.bind_address);
  apply(o.lcm_url, c.lcm_url);
  apply(o.button_device, c.button.device);
  apply(o.ouster_http, c.ouster.http_url);
  apply(o.static_dir, c.http.static_dir);
  apply(o.http_port, c.http.port);
  apply(o.lidar_port, c.ouster.lidar_port);
  apply(o.imu_port, c.ouster.imu_port);
  apply(o.pnstudio_port, c.pnstudio_port);
  apply(o.rotate_bytes, c.rotate_bytes);
  apply(o.min_free_bytes, c.min_free_bytes);
  apply(o.rotate_seconds, c.rotate_seconds);
  apply(o.stream_timeout_s, c.stream_timeout_s);
  if (o.no_configure) c.ouster.configure = false;
  if (o.no_odometry) c.live_odometry = false;
}

int run_daemon(const std::string& rig, const Overrides& o, const char* argv0) {
  CaptureConfig config = load_rig(rig);
  apply_overrides(o, config);
  // Signals are taken by sigwait below, so every thread started from here on has them blocked.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  Daemon daemon(config);
  daemon.run();
  const ControlHandlers handlers = daemon.control_handlers();
  std::unique_ptr<ControlServer> control;
  if (!config.control_socket.empty()) control = std::make_unique<ControlServer>(config.control_socket, handlers);
  std::unique_ptr<HttpApi> http;
  if (config.http.port != 0)
    http = std::make_unique<HttpApi>(config.http, find_static_dir(config.http.static_dir, argv0), handlers);
  std::unique_ptr<Button> button;
  if (!config.button.device.empty())
    button = std::make_unique<Button>(config.button.device, config.button.key, [&daemon] {
      if (daemon.status().writer.recording)
        daemon.stop_recording("button");
      else if (const std::string why = daemon.start_recording(); !why.empty())
        std::cerr << "hisc-capture: button: not started: " << why << std::endl;
    });
  if (o.record)
    if (const std::string why = daemon.start_recording(); !why.empty()) throw hisc::Error("not recording: " + why);

  std::cout << "ready lidar=" << config.ouster.lidar_port << " imu=" << config.ouster.imu_port
            << " pnstudio=" << config.pnstudio_port << " http=" << config.http.port
            << " control=" << config.control_socket << std::endl;
  int sig = 0;
  sigwait(&signals, &sig);
  std::cerr << "hisc-capture: " << (sig == SIGINT ? "SIGINT" : "SIGTERM") << ", stopping" << std::endl;
  button.reset();
  http.reset();
  control.reset();
  daemon.shutdown();
  return 0;
}

int remote(const std::string& command, const std::string& socket, const std::string& rig) {
  std::string path = socket;
  if (path.empty()) path = rig.empty() ? CaptureConfig{}.control_socket : load_rig(rig).control_socket;
  const auto answer = nlohmann::json::parse(control_request(path, command), nullptr, false);
  if (!answer.is_object()) throw hisc::file_error(path, "the daemon's answer is not JSON");
  if (answer.contains("status")) std::cout << answer["status"].dump(1) << std::endl;
  if (!answer.value("ok", false)) {
    std::cerr << "hisc-capture: " << command << ": " << answer.value("error", "refused") << std::endl;
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The capture daemon: Ouster and PN Studio streams into one crash-safe LCM log (docs/capture.md)."};
  app.require_subcommand(1);
  Overrides o;
  std::string rig;
  auto* run = app.add_subcommand("run", "run the daemon in the foreground until SIGINT or SIGTERM");
  run->add_option("--rig", rig, "rig file (common/config/rig.json)")->required()->check(CLI::ExistingFile);
  run->add_option("--output", o.output, "output folder (capture.output_dir)");
  run->add_option("--metadata", o.metadata, "Ouster metadata file: do not ask the sensor");
  run->add_option("--http-port", o.http_port, "HTTP API port, 0 for none (capture.http.port)")
      ->check(CLI::Range(0, 65535));
  run->add_option("--control-socket", o.control_socket, "unix control socket, \"\" for none");
  run->add_option("--lidar-port", o.lidar_port, "Ouster lidar UDP port")
      ->check(CLI::Range(1, 65535));
  run->add_option("--imu-port", o.imu_port, "Ouster IMU UDP port")
      ->check(CLI::Range(1, 65535));
  run->add_option("--pnstudio-port", o.pnstudio_port, "PN Studio UDP port")
      ->check(CLI::Range(1, 65535));
  run->add_option("--bind", o.bind, "address the UDP sockets bind (capture.bind_address)");
  run->add_option("--lcm-url", o.lcm_url, "LCM URL, \"\" to publish nothing");
  run->add_option("--button-device", o.button_device, "input device of the button, \"\" for none");
  run->add_option("--ouster-http", o.ouster_http, "base URL of the sensor's HTTP API (e.g. an emulator)");
  run->add_option("--static-dir", o.static_dir, "folder of the phone page");
  run->add_option("--rotate-bytes", o.rotate_bytes, "rotate log files at this size")
      ->check(CLI::Range(int64_t(1) << 16, int64_t(1) << 50));
  run->add_option("--rotate-seconds", o.rotate_seconds, "rotate log files at this age")
      ->check(CLI::PositiveNumber);
  run->add_option("--min-free-bytes", o.min_free_bytes, "stop recording below this free space")
      ->check(CLI::NonNegativeNumber);
  run->add_option("--stream-timeout", o.stream_timeout_s, "seconds of silence before a stream is reported dead")
      ->check(CLI::PositiveNumber);
  run->add_flag("--no-configure", o.no_configure, "do not configure the sensor, only fetch its metadata");
  run->add_flag("--record", o.record, "start recording at once");
  run->add_flag("--no-odometry", o.no_odometry, "logging only: no live odometry, sync jumps or map");

  std::string socket;
  std::vector<CLI::App*> remotes;
  for (const char* name : {"start", "stop", "status"}) {
    auto* sub = app.add_subcommand(name, std::string(name) + " (talks to the running daemon)");
    sub->add_option("--control-socket", socket, "the daemon's control socket");
    sub->add_option("--rig", rig, "rig file naming the control socket")->check(CLI::ExistingFile);
    remotes.push_back(sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  try {
    if (run->parsed()) return run_daemon(rig, o, argv[0]);
    for (auto* sub : remotes)
      if (sub->parsed()) return remote(sub->get_name(), socket, rig);
  } catch (const hisc::Error& e) {
    std::cerr << "hisc-capture: " << e.what() << std::endl;
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "hisc-capture: " << e.what() << std::endl;
    return 1;
  }
  return 2;
}
