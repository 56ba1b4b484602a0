// Datagrams of any content through the whole decoder (classify, check, assemble, points) under real metadata.
// Input: one byte choosing the metadata, then records of u16 length, u8 stream (0 by port, 1 lidar, 2 IMU), bytes.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "io/error.hpp"
#include "ouster/decoder.hpp"
#include "ouster/metadata.hpp"
#include "ouster/xyz_lut.hpp"

namespace {

struct Sensor {
  hisc::ouster::SensorInfo info;
  hisc::ouster::XyzLut lut;
};

std::vector<Sensor> load_sensors() {
  const char* env = std::getenv("HISC_SHARED_DATA");
  const std::string dir = std::string(env ? env : HISC_SOURCE_DIR "/../shared/data") + "/ouster/pcaps/";
  std::vector<Sensor> out;
  for (const char* name : {"crc_test.json", "OS-1-32-G_v2.1.1_1024x10.json", "OS-0-32-U1_v2.2.0_1024x10.json",
                           "OS-1-128_767798045_1024x10_20230712_120049.json", "imu_zm_no_lidar_0.json",
                           "windowed_frame1_0.json", "OS-2-128-U1_v2.3.0_1024x10.json"}) {
    auto info = hisc::ouster::load_metadata(dir + name);  // a missing file fails the fuzz run loudly
    out.push_back({info, hisc::ouster::make_xyz_lut(info)});
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<Sensor> sensors = load_sensors();
  if (size < 1) return 0;
  const Sensor& s = sensors[data[0] % sensors.size()];
  hisc::ouster::Decoder decoder(s.info);
  hisc::ouster::Decoded out;
  const auto port = [](const std::optional<int>& p) { return uint16_t(p.value_or(7502)); };
  size_t at = 1;
  while (at + 3 <= size) {
    const size_t len = std::min<size_t>(size_t(data[at]) | size_t(data[at + 1]) << 8, size - at - 3);
    const uint8_t kind = data[at + 2] % 3;
    hisc::io::Datagram d;
    d.dst_port = kind == 2 ? port(s.info.udp_port_imu) : port(s.info.udp_port_lidar);
    d.payload.assign(data + at + 3, data + at + 3 + len);
    at += 3 + len;
    std::optional<hisc::ouster::Stream> stream;
    if (kind == 1) stream = hisc::ouster::Stream::lidar;
    if (kind == 2) stream = hisc::ouster::Stream::imu;
    decoder.add(d, stream, out);
  }
  decoder.finish(out);
  for (const auto& frame : out.frames) hisc::ouster::range_to_xyz(s.lut, frame.range);
  return 0;
}
