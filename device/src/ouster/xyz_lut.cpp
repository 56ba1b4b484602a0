// Built with -ffp-contract=off: a fused multiply-add would round differently from ouster-sdk.
#include "ouster/xyz_lut.hpp"

#include <cmath>

namespace hisc::ouster {

XyzLut make_xyz_lut(const SensorInfo& info) {
  const int w = info.format.columns_per_frame, h = info.format.pixels_per_column;
  const Mat4& b = info.beam_to_lidar_transform;
  const Mat4& t = info.lidar_to_sensor_transform;
  const double b03 = b(0, 3), b23 = b(2, 3);
  const double n = b23 == 0 ? b03 : std::sqrt(b03 * b03 + b23 * b23);
  XyzLut lut;
  lut.width = w;
  lut.height = h;
  lut.direction.resize(size_t(w) * size_t(h) * 3);
  lut.offset.resize(lut.direction.size());
  for (int r = 0; r < h; ++r) {
    const double azimuth = -info.beam_azimuth_angles[size_t(r)] * M_PI / 180.0;
    const double altitude = info.beam_altitude_angles[size_t(r)] * M_PI / 180.0;
    for (int c = 0; c < w; ++c) {
      const double encoder = 2.0 * M_PI - c * (M_PI * 2.0 / w);
      const double d[3] = {std::cos(encoder + azimuth) * std::cos(altitude),
                           std::sin(encoder + azimuth) * std::cos(altitude), std::sin(altitude)};
      const double o[3] = {std::cos(encoder) * b03 - d[0] * n, std::sin(encoder) * b03 - d[1] * n, -d[2] * n + b23};
      const size_t i = (size_t(r) * size_t(w) + size_t(c)) * 3;
      for (int k = 0; k < 3; ++k) {
        // R d summed column by column, as Eigen does; the mm -> m scale comes last.
        const double dk = d[0] * t(k, 0) + d[1] * t(k, 1) + d[2] * t(k, 2);
        const double ok = o[0] * t(k, 0) + o[1] * t(k, 1) + o[2] * t(k, 2) + t(k, 3);
        lut.direction[i + size_t(k)] = dk * 0.001;
        lut.offset[i + size_t(k)] = ok * 0.001;
      }
    }
  }
  return lut;
}

void range_to_xyz(const XyzLut& lut, const std::vector<uint32_t>& range, double* xyz) {
  const size_t n = range.size();
  const uint32_t* __restrict r = range.data();
  const double* __restrict dir = lut.direction.data();
  const double* __restrict off = lut.offset.data();
  double* __restrict out = xyz;
  for (size_t p = 0; p < n; ++p) {
    // A branch, not a select: pixels without a return skip reading the table.
    if (r[p] == 0) {
      out[p * 3] = out[p * 3 + 1] = out[p * 3 + 2] = 0.0;
      continue;
    }
    const double rp = double(r[p]);
    for (size_t k = 0; k < 3; ++k) out[p * 3 + k] = rp * dir[p * 3 + k] + off[p * 3 + k];
  }
}

std::vector<double> range_to_xyz(const XyzLut& lut, const std::vector<uint32_t>& range) {
  std::vector<double> xyz(range.size() * 3);
  range_to_xyz(lut, range, xyz.data());
  return xyz;
}

}  // namespace hisc::ouster
