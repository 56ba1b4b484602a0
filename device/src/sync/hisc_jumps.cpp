// hisc-jumps: the live jump detector run on a recorded height signal: "time height" lines (seconds, metres) or
// a TUM trajectory (its z). Prints one JSON object per detected jump, as the SYNC channel would carry it.
#include <CLI/CLI.hpp>
#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "io/error.hpp"
#include "sync/live_jump_detector.hpp"

using namespace hisc;

int main(int argc, char** argv) {
  CLI::App app{"Detect the sync jumps in a height signal: 'time height' lines, or a TUM trajectory with --tum."};
  std::string input, stream = "lidar";
  bool tum = false;
  sync::JumpDetectorOptions options;
  app.add_option("input", input, "text file")->required()->check(CLI::ExistingFile);
  app.add_flag("--tum", tum, "the input is a TUM trajectory (time x y z qx qy qz qw): its z is the height");
  app.add_option("--stream", stream, "stream name of the events");
  app.add_option("--rise", options.rise_m, "rise above the standing level that starts a jump, m");
  app.add_option("--end-after", options.end_after_s, "a jump this long after the start jump is the end jump, s");
  CLI11_PARSE(app, argc, argv);
  try {
    std::ifstream in(input);
    if (!in) throw file_error(input, "cannot read");
    sync::LiveJumpDetector detector(options);
    std::string line;
    int64_t line_number = 0;
    while (std::getline(in, line)) {
      ++line_number;
      if (line.empty() || line[0] == '#') continue;
      std::istringstream fields(line);
      double t = 0, a = 0, b = 0, z = 0;
      const bool ok = tum ? bool(fields >> t >> a >> b >> z) : bool(fields >> t >> z);
      if (!ok || !std::isfinite(t))
        throw file_error(input, "line " + std::to_string(line_number) + ": expected " +
                                    (tum ? "time x y z qx qy qz qw" : "time height"));
      const auto event = detector.add(int64_t(std::llround(t * 1e9)), z);
      if (!event) continue;
      const nlohmann::json j = {{"stream", stream},
                                {"kind", event->kind == sync::JumpKind::start ? "start" : "end"},
                                {"peak_time_s", double(event->peak_time_ns) * 1e-9},
                                {"peak_height_m", event->peak_height_m},
                                {"prominence_m", event->prominence_m},
                                {"fit_stderr_s", event->fit_stderr_ns < 0 ? -1.0 : event->fit_stderr_ns * 1e-9},
                                {"flight_samples", event->flight_samples}};
      std::cout << j.dump() << "\n";
    }
  } catch (const Error& e) {
    std::cerr << "hisc-jumps: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
