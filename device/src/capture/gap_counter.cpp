#include "capture/gap_counter.hpp"

#include <cmath>

#include "io/bytes.hpp"

namespace hisc::capture {

int64_t SequenceGaps::add(int64_t position) {
  int64_t found = 0;
  if (last_) {
    const int64_t step = position - *last_;
    if (step <= 0) return 0;  // repeated or late: neither new nor missing
    if (step <= max_jump_) found = step - 1;
  }
  last_ = position;
  gaps_ += found;
  return found;
}

LidarGaps::LidarGaps(const ouster::PacketFormat& format)
    : format_(format),
      packets_per_frame_(format.columns_per_packet > 0 ? format.columns_per_frame / format.columns_per_packet : 1),
      seq_(int64_t(packets_per_frame_) * 20) {}  // a second of frames at 20 Hz; more is a restart

int64_t LidarGaps::add(const uint8_t* packet) {
  const uint32_t frame_id = ouster::lidar_frame_id(format_, packet);
  if (last_frame_id_) frame_unwrapped_ += ouster::frame_id_diff(format_, *last_frame_id_, frame_id);
  last_frame_id_ = frame_id;
  // The first column's measurement id as sent, valid column or not (a decoder zeroes invalid columns).
  const uint16_t measurement_id =
      io::read_le<uint16_t>(packet + format_.layout.packet_header + ouster::kColumnMeasurementId);
  const int slot = format_.columns_per_packet > 0 ? measurement_id / format_.columns_per_packet : 0;
  return seq_.add(frame_unwrapped_ * packets_per_frame_ + slot);
}

int64_t TimestampGaps::add(uint64_t sensor_ns) {
  int64_t found = 0;
  if (last_ && sensor_ns > *last_) {
    const double steps = double(sensor_ns - *last_) / double(period_ns_);
    // Up to a second of missing packets; a longer silence is a restarted sensor, not gaps.
    if (steps >= 1.5 && steps * double(period_ns_) <= 1e9) found = int64_t(std::llround(steps)) - 1;
  }
  if (!last_ || sensor_ns > *last_) last_ = sensor_ns;
  gaps_ += found;
  return found;
}

}  // namespace hisc::capture
