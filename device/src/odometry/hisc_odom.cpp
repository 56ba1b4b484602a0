// hisc-odom: the device's LiDAR-inertial odometry run offline on a pcap + metadata or on a capture log (the
// device's rotated capture-NNNN.lcm files given in order are read as one recording).
// Writes the trajectory in TUM format (time x y z qx qy qz qw: the sensor's pose at each scan's end, time in
// seconds of the sensor clock), optionally KITTI, and prints the time spent per scan.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>

#include "io/error.hpp"
#include "odometry/odometry.hpp"
#include "odometry/scan_builder.hpp"
#include "odometry/trajectory_io.hpp"
#include "ouster/packet_source.hpp"

using namespace hisc;
using namespace hisc::odometry;

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + long(k), v.end());
  return v[k];
}

const char* state_name(TrackingState s) {
  switch (s) {
    case TrackingState::initializing: return "initializing";
    case TrackingState::tracking: return "tracking";
    case TrackingState::degraded: return "degraded";
    case TrackingState::lost: return "lost";
  }
  return "?";
}

// The process's peak resident memory, MiB (VmHWM of /proc/self/status; 0 where there is none).
double peak_rss_mib() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "VmHWM:") {
      double kib = 0;
      status >> kib;
      return kib / 1024.0;
    }
  }
  return 0.0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"LiDAR-inertial odometry of an Ouster recording (pcap + metadata, or a capture log): "
               "the trajectory in TUM format."};
  std::vector<std::string> inputs, logs;
  std::string meta, out, kitti, per_scan;
  int64_t start_frame = 0, max_frames = -1, loops = 1;
  bool progress = false, no_body_mask = false;
  double tilt_deg = 45.0;
  app.add_option("input", inputs, "pcap/pcapng file (metadata: --meta or the .json beside it) or capture log; "
                                  "several: one recording in its order")
      ->check(CLI::ExistingFile);
  app.add_option("--log", logs, "capture logs (.lcm) in recording order, instead of INPUT (a device session: "
                                "--log SESSION/capture-*.lcm); repeatable")
      ->check(CLI::ExistingFile);
  app.add_option("--meta", meta, "metadata JSON (default: the log's OUSTER_METADATA or INPUT's .json)")
      ->check(CLI::ExistingFile);
  app.add_option("-o,--out", out, "TUM trajectory to write")->required();
  app.add_option("--kitti", kitti, "also write the trajectory in KITTI format");
  app.add_option("--per-scan", per_scan, "CSV of every scan: frame_id, time_ns, state, points, "
                                         "correspondences, fitness, constraint ratio, wall and CPU ms");
  app.add_option("--start-frame", start_frame, "skip this many frames first (IMU samples still count)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--max-frames", max_frames, "process at most this many frames")->check(CLI::PositiveNumber);
  app.add_option("--loops", loops, "replay the input this many times, each after the last in time (a long "
                                   "capture from a short one: the map's memory bound)")
      ->check(CLI::PositiveNumber);
  app.add_option("--tilt", tilt_deg, "mount tilt of the spin axis, degrees forward (the body mask's axis)");
  app.add_flag("--no-body-mask", no_body_mask, "keep points on a body below the sensor (not head-mounted)");
  app.add_flag("--progress", progress, "report progress on stderr");
  CLI11_PARSE(app, argc, argv);
  if (inputs.empty() == logs.empty()) {
    std::cerr << "hisc-odom: error: give either INPUT or --log FILE, not both and not neither\n";
    return 2;
  }
  if (inputs.empty()) inputs = logs;
  // What messages about the whole recording name.
  const std::string input = inputs.size() == 1 ? inputs.front()
                                               : inputs.front() + " .. " + inputs.back() + " (" +
                                                     std::to_string(inputs.size()) + " files)";
  try {
    auto source = std::make_unique<ouster::PacketSource>(inputs, meta);
    const ouster::SensorInfo info = source->info();
    ScanOptions scan_options;
    scan_options.mask.enabled = !no_body_mask;
    scan_options.mask.down = mount_down_direction(tilt_deg);
    const ScanBuilder builder(info, scan_options);
    Odometry odometry({}, info.imu_to_sensor_transform.topLeftCorner<3, 3>());
    TrajectoryWriter tum(out, TrajectoryWriter::Format::tum);
    std::unique_ptr<TrajectoryWriter> kitti_writer;
    if (!kitti.empty()) kitti_writer = std::make_unique<TrajectoryWriter>(kitti, TrajectoryWriter::Format::kitti);
    std::FILE* per_scan_file = nullptr;
    if (!per_scan.empty()) {
      per_scan_file = std::fopen(per_scan.c_str(), "w");
      if (!per_scan_file) throw file_error(per_scan, "cannot write");
      std::fprintf(per_scan_file, "frame_id,time_ns,state,points,correspondences,fitness_m,constraint_ratio,ms,cpu_ms\n");
    }
    std::vector<double> ms, cpu;
    int64_t seen = 0, processed = 0, lost = 0, degraded = 0, no_time = 0, diverged = 0;
    // Each replay is shifted to start 50 ms after the last one ended (sensor clock).
    int64_t shift_ns = 0, first_ns = -1, last_ns = 0;
    ouster::Decoded batch;
    for (int64_t loop = 0; loop < loops; ++loop) {
      if (loop > 0) {
        source = std::make_unique<ouster::PacketSource>(inputs, meta);
        shift_ns = last_ns + 50'000'000 - first_ns;
        seen = 0;
      }
      bool more = true;
      while (more && (max_frames < 0 || processed < max_frames * (loop + 1))) {
        more = source->next(batch);
        for (const auto& s : batch.imu) odometry.add_imu(int64_t(s.timestamp) + shift_ns, s.accel, s.gyro);
        for (auto& frame : batch.frames) {
          if (seen++ < start_frame || (max_frames >= 0 && processed >= max_frames * (loop + 1))) continue;
          ++processed;
          for (auto& t : frame.timestamp)
            if (t != 0) t = uint64_t(int64_t(t) + shift_ns);
          const Scan scan = builder.build(frame);
          const OdometryResult r = odometry.add_scan(scan);
          ms.push_back(r.processing_ms);
          cpu.push_back(r.cpu_ms);
          if (per_scan_file)
            std::fprintf(per_scan_file, "%u,%lld,%s,%d,%d,%.4f,%.4f,%.3f,%.3f\n", r.frame_id, (long long)r.time_ns,
                         state_name(r.state), r.num_points, r.correspondences, r.fitness, r.constraint_ratio,
                         r.processing_ms, r.cpu_ms);
          if (r.time_ns == 0) {
            ++no_time;
            continue;
          }
          if (loop == 0 && first_ns < 0) first_ns = r.time_ns;
          last_ns = std::max(last_ns, r.time_ns);
          lost += r.state == TrackingState::lost;
          degraded += r.state == TrackingState::degraded;
          if (r.diverged && diverged++ == 0)
            std::fprintf(stderr, "hisc-odom: warning: %s: the odometry diverged at frame %u (speed over %.0f m/s): "
                         "its velocity was dropped, the trajectory from here is not to be trusted\n",
                         input.c_str(), r.frame_id, odometry.options().max_speed_mps);
          if (r.state == TrackingState::initializing) continue;
          tum.write(r.time_ns, r.pose);
          if (kitti_writer) kitti_writer->write(r.time_ns, r.pose);
          if (progress && processed % 20 == 0)
            std::fprintf(stderr, "\rhisc-odom: %lld scans, %.1f ms last, map %zu voxels, peak RSS %.0f MiB",
                         (long long)processed, r.processing_ms, odometry.map().size(), peak_rss_mib());
        }
        batch.frames.clear();
        batch.imu.clear();
      }
      if (loops > 1)
        std::fprintf(stderr, "hisc-odom: replay %lld of %lld: %lld scans, map %zu voxels, peak RSS %.0f MiB\n",
                     (long long)loop + 1, (long long)loops, (long long)processed, odometry.map().size(),
                     peak_rss_mib());
    }
    if (progress) std::fprintf(stderr, "\n");
    tum.close();
    if (kitti_writer) kitti_writer->close();
    if (per_scan_file) std::fclose(per_scan_file);
    std::printf("hisc-odom: %lld scans (%lld degraded, %lld lost, %lld diverged, %lld without time), %.2f ms median, "
                "%.2f ms p99 per scan (CPU %.2f / %.2f ms), map %zu voxels, peak RSS %.0f MiB -> %s\n",
                (long long)processed, (long long)degraded, (long long)lost, (long long)diverged, (long long)no_time,
                percentile(ms, 0.5), percentile(ms, 0.99), percentile(cpu, 0.5), percentile(cpu, 0.99),
                odometry.map().size(), peak_rss_mib(), out.c_str());
    if (processed == 0) {
      std::cerr << "hisc-odom: error: " << input << ": no lidar frames\n";
      return 1;
    }
  } catch (const Error& e) {
    std::cerr << "hisc-odom: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
