// hisc-bench-ouster: decode throughput of the C++ Ouster decoder on one core, in points per second.
// The real frame of a pcap is replayed as a stream of frames with counting frame ids, held in memory, and
// decoded end to end: classification, packet checks (CRC included where the firmware writes one), frame
// assembly and XYZ.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <iostream>

#include "io/error.hpp"
#include "io/pcap_reader.hpp"
#include "ouster/crc64.hpp"
#include "ouster/decoder.hpp"
#include "ouster/metadata.hpp"
#include "ouster/xyz_lut.hpp"

using namespace hisc;

namespace {

constexpr double kSensorPointsPerSecond = 2'621'440.0;  // OS1-128 at 1024x20 or 2048x10

std::vector<io::Datagram> replayed_stream(const std::string& pcap, const ouster::SensorInfo& info, int frames) {
  io::PcapReader reader(pcap);
  std::vector<io::Datagram> one;
  io::Datagram d;
  while (reader.next(d)) one.push_back(d);
  const auto format = ouster::make_packet_format(info);
  std::vector<io::Datagram> out;
  for (int k = 0; k < frames; ++k) {
    for (io::Datagram copy : one) {
      if (copy.payload.size() == size_t(format.lidar_packet_size) && info.format.lidar_profile != ouster::LidarProfile::LEGACY) {
        uint16_t id;
        std::memcpy(&id, copy.payload.data() + 2, 2);
        id = uint16_t(id + k);
        std::memcpy(copy.payload.data() + 2, &id, 2);
        // The CRC covers the frame id: recompute it so that the packets stay valid.
        if (format.lidar_crc) {
          const uint64_t crc = ouster::crc64(copy.payload.data(), copy.payload.size() - 8);
          std::memcpy(copy.payload.data() + copy.payload.size() - 8, &crc, 8);
        }
      }
      out.push_back(std::move(copy));
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Decode throughput of the C++ Ouster decoder on one core (points per second)."};
  std::string pcap, meta;
  int frames = 200, repeat = 3;
  app.add_option("pcap", pcap, "a real recording")->required()->check(CLI::ExistingFile);
  app.add_option("--meta", meta, "its metadata JSON")->required()->check(CLI::ExistingFile);
  app.add_option("--frames", frames, "frames to replay")->check(CLI::PositiveNumber);
  app.add_option("--repeat", repeat, "runs; the best is reported")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  try {
    const auto info = ouster::load_metadata(meta);
    const auto stream = replayed_stream(pcap, info, frames);
    const auto lut = ouster::make_xyz_lut(info);
    double best = 1e30;
    size_t points = 0, emitted = 0;
    double checksum = 0;
    std::vector<double> xyz(size_t(info.format.columns_per_frame) * size_t(info.format.pixels_per_column) * 3);
    for (int r = 0; r < repeat; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      ouster::Decoder decoder(info);
      ouster::Decoded out;
      points = emitted = 0;
      auto consume = [&] {
        for (auto& f : out.frames) {
          ouster::range_to_xyz(lut, f.range, xyz.data());
          checksum += xyz[xyz.size() / 2];  // keeps the work observable
          points += f.range.size();
          ++emitted;
          decoder.recycle(std::move(f));
        }
        out.frames.clear();
        out.imu.clear();
      };
      for (const auto& d : stream) {
        decoder.add(d, std::nullopt, out);
        if (!out.frames.empty()) consume();
      }
      decoder.finish(out);
      consume();
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    const double rate = double(points) / best;
    std::printf("C++ decoder: %zu frames of %dx%d (%s), %.1f M points/s, %.1f x the sensor's 2,621,440 points/s "
                "(one core, best of %d; checksum %.3f)\n",
                emitted, info.format.pixels_per_column, info.format.columns_per_frame,
                ouster::name(info.format.lidar_profile), rate / 1e6,
                rate / kSensorPointsPerSecond, repeat, checksum);
  } catch (const Error& e) {
    std::cerr << "hisc-bench-ouster: error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
