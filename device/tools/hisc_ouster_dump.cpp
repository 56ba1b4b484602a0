// hisc-ouster-dump: decodes an Ouster pcap/pcapng or LCM log into one .npy per array, the same arrays
// the Python decoder dumps, so the two implementations compare array by array.
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>

#include "io/error.hpp"
#include "io/npy_writer.hpp"
#include "ouster/packet_source.hpp"
#include "ouster/xyz_lut.hpp"

using namespace hisc;
using namespace hisc::ouster;

namespace {

constexpr const char* kProgram = "hisc-ouster-dump";

// The frames and samples as the dump arrays, filled as they arrive.
struct Arrays {
  std::vector<int64_t> frame_id;
  std::vector<double> xyz;
  std::vector<uint32_t> range, status;
  std::vector<uint64_t> timestamp, imu_ts;
  std::vector<uint16_t> measurement_id;
  std::vector<double> imu_accel, imu_gyro;
  std::vector<bool> frame_complete;

  void add(const Decoded& d, const XyzLut& lut) {
    for (const LidarFrame& f : d.frames) {
      frame_id.push_back(f.frame_id);
      const std::vector<double> points = range_to_xyz(lut, f.range);
      xyz.insert(xyz.end(), points.begin(), points.end());
      range.insert(range.end(), f.range.begin(), f.range.end());
      timestamp.insert(timestamp.end(), f.timestamp.begin(), f.timestamp.end());
      measurement_id.insert(measurement_id.end(), f.measurement_id.begin(), f.measurement_id.end());
      status.insert(status.end(), f.status.begin(), f.status.end());
      frame_complete.push_back(f.complete);
    }
    for (const ImuSample& s : d.imu) {
      imu_ts.push_back(s.timestamp);
      imu_accel.insert(imu_accel.end(), s.accel.data(), s.accel.data() + 3);
      imu_gyro.insert(imu_gyro.end(), s.gyro.data(), s.gyro.data() + 3);
    }
  }

  void write(const std::string& dir, const SensorInfo& info) const {
    std::filesystem::create_directories(dir);
    const size_t f = frame_id.size(), n = imu_ts.size();
    const size_t h = size_t(info.format.pixels_per_column), w = size_t(info.format.columns_per_frame);
    auto path = [&](const char* name) { return (std::filesystem::path(dir) / (std::string(name) + ".npy")).string(); };
    io::write_npy(path("frame_id"), {f}, frame_id);
    io::write_npy(path("xyz"), {f, h, w, 3}, xyz);
    io::write_npy(path("range"), {f, h, w}, range);
    io::write_npy(path("timestamp"), {f, w}, timestamp);
    io::write_npy(path("measurement_id"), {f, w}, measurement_id);
    io::write_npy(path("status"), {f, w}, status);
    io::write_npy(path("imu_ts"), {n}, imu_ts);
    io::write_npy(path("imu_accel"), {n, 3}, imu_accel);
    io::write_npy(path("imu_gyro"), {n, 3}, imu_gyro);
    io::write_npy_bool(path("frame_complete"), {f}, frame_complete);
    io::write_npy_string(path("profile"), name(info.format.lidar_profile));
    io::write_npy_string(path("lidar_mode"), info.lidar_mode);
  }
};

std::string rejects(const RejectCounts& lidar, const RejectCounts& imu) {
  std::ostringstream s;
  for (size_t r = 1; r < kRejectReasons; ++r)
    if (lidar[r] + imu[r]) s << (s.tellp() ? ", " : "") << lidar[r] + imu[r] << " " << name(Reject(r));
  return s.tellp() ? s.str() : "none";
}

std::string summary(const std::string& input, const SensorInfo& info, const DecodeStats& s, size_t imu_samples) {
  std::ostringstream o;
  o << input << ": " << name(info.format.lidar_profile) << " " << (info.lidar_mode.empty() ? "?" : info.lidar_mode)
    << ", " << s.frames.complete + s.frames.partial << " frames (" << s.frames.complete << " complete, "
    << s.frames.partial << " partial), " << imu_samples << " IMU samples, from " << s.lidar_packets << " lidar and "
    << s.imu_packets << " IMU packets; rejected: " << rejects(s.lidar_rejects, s.imu_rejects) << "; "
    << s.frames.late << " late and " << s.frames.duplicate << " duplicate lidar packets; " << s.other_port
    << " datagrams on other ports.";
  return o.str();
}

int fail(const std::string& what, int code) {
  std::cerr << kProgram << ": error: " << what << "\n";
  return code;
}

uint64_t datagrams_seen(const DecodeStats& s) {
  uint64_t n = s.lidar_packets + s.imu_packets + s.other_port;
  for (size_t r = 0; r < kRejectReasons; ++r) n += s.lidar_rejects[r] + s.imu_rejects[r];
  return n;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Decode an Ouster pcap/pcapng or LCM log into one .npy file per array."};
  std::string input, meta, out_dir;
  app.add_option("INPUT", input, "pcap/pcapng file, or LCM log (.lcm)")->required();
  app.add_option("--meta", meta, "metadata JSON (default: the log's OUSTER_METADATA, or INPUT's .json beside it)");
  app.add_option("-o,--out", out_dir, "output directory")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    return fail(e.what(), 2);
  }

  std::optional<PacketSource> source;
  Arrays arrays;
  std::optional<Error> damage;
  try {
    source.emplace(input, meta);
    const XyzLut lut = make_xyz_lut(source->info());
    Decoded d;
    try {
      while (source->next(d)) {
        arrays.add(d, lut);
        d = Decoded{};
      }
    } catch (const Error& e) {
      damage = e;  // everything before the damage is still written
    }
    const DecodeStats stats = source->stats();
    if (stats.lidar_packets + stats.imu_packets == 0) {
      if (damage) throw *damage;
      const uint64_t seen = datagrams_seen(stats);
      return fail(input + ": no Ouster packets" +
                      (seen ? " among its " + std::to_string(seen) + " datagrams (wrong --meta?)" : ""),
                  1);
    }
    arrays.write(out_dir, source->info());
    std::cout << summary(input, source->info(), stats, arrays.imu_ts.size()) << "\n";
  } catch (const Error& e) {
    return fail(e.what(), 2);
  } catch (const std::exception& e) {
    return fail(input + ": " + e.what(), 2);
  }
  // A damaged tail loses nothing before it, as the Python dump: a warning, not a failure.
  if (damage) std::cerr << kProgram << ": warning: " << damage->what() << "\n";
  return 0;
}
