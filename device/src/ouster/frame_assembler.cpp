#include "ouster/frame_assembler.hpp"

#include "ouster/lidar_packet.hpp"

namespace hisc::ouster {

namespace {

// Packet slots the column window covers; a window with last < first wraps past column 0.
std::vector<bool> window_slots(const PacketFormat& f) {
  const int slots = (f.columns_per_frame + f.columns_per_packet - 1) / f.columns_per_packet;
  const int first = f.column_window.first / f.columns_per_packet, last = f.column_window.last / f.columns_per_packet;
  std::vector<bool> in(size_t(slots), false);
  for (int s = 0; s < slots; ++s) in[size_t(s)] = last >= first ? (s >= first && s <= last) : (s >= first || s <= last);
  return in;
}

}  // namespace

FrameAssembler::FrameAssembler(const PacketFormat& format)
    : format_(format),
      in_window_(window_slots(format)),
      tile_(size_t(format.columns_per_packet) * size_t(format.pixels_per_column)),
      tile2_(format.layout.range2.present() ? tile_.size() : 0),
      columns_(size_t(format.columns_per_packet)) {}

void FrameAssembler::recycle(LidarFrame&& frame) {
  if (spare_.size() < 2) spare_.push_back(std::move(frame));
}

FrameAssembler::Open FrameAssembler::open_frame(uint32_t frame_id) {
  const size_t w = size_t(format_.columns_per_frame), h = size_t(format_.pixels_per_column);
  Open o;
  if (!spare_.empty()) {
    o.frame = std::move(spare_.back());  // assign() below refills its buffers in place
    spare_.pop_back();
    o.frame.packets = 0;
    o.frame.complete = false;
  }
  o.frame.frame_id = frame_id;
  o.frame.width = int(w);
  o.frame.height = int(h);
  o.frame.range.assign(w * h, 0);
  if (format_.layout.range2.present()) o.frame.range2.assign(w * h, 0);
  o.frame.timestamp.assign(w, 0);
  o.frame.measurement_id.assign(w, 0);
  o.frame.status.assign(w, 0);
  o.held.assign(in_window_.size(), false);
  for (bool in : in_window_) o.missing += in;
  return o;
}

void FrameAssembler::add(const uint8_t* packet, std::vector<LidarFrame>& out) {
  Open* open = frame_for(lidar_frame_id(format_, packet), out);
  if (!open) {
    ++stats_.late;
    return;
  }
  fill(*open, packet);
  settle(out);
}

FrameAssembler::Open* FrameAssembler::frame_for(uint32_t id, std::vector<LidarFrame>& out) {
  if (!current_) {
    if (last_emitted_ && frame_id_diff(format_, *last_emitted_, id) <= 0) return nullptr;
    current_ = open_frame(id);
  }
  const int64_t d = frame_id_diff(format_, current_->frame.frame_id, id);
  if (d < 0) return nullptr;
  if (d == 0) return &*current_;
  if (!pending_) pending_ = open_frame(id);
  const int64_t dp = frame_id_diff(format_, pending_->frame.frame_id, id);
  if (dp == 0) return &*pending_;
  // A second newer frame: the current one can wait no longer.
  emit_current(out);
  if (dp < 0) {  // it falls between the two: it becomes the current frame, before the pending one
    pending_ = std::move(current_);
    current_ = open_frame(id);
    return &*current_;
  }
  return frame_for(id, out);
}

void FrameAssembler::fill(Open& open, const uint8_t* packet) {
  LidarFrame& f = open.frame;
  const size_t slot = size_t(packet_slot(format_, packet));
  if (slot < open.held.size()) {
    if (open.held[slot]) ++stats_.duplicate;
    else open.missing -= in_window_[slot];
    open.held[slot] = true;
  }
  ++f.packets;
  // Columns are decoded into a column-major tile first, then written row by row: writing the row-major
  // image column by column would touch a new page per pixel.
  const size_t h = size_t(f.height), w = size_t(f.width);
  int* columns = columns_.data();
  int n = 0;
  for (int i = 0; i < format_.columns_per_packet; ++i) {
    const LidarColumn c = lidar_column(format_, packet, i);
    const int m = c.measurement_id;
    if (m >= f.width || !c.valid()) continue;  // invalid columns stay 0, as in ouster-sdk
    f.timestamp[size_t(m)] = c.timestamp;
    f.measurement_id[size_t(m)] = c.measurement_id;
    f.status[size_t(m)] = c.status;
    column_field(format_, format_.layout.range, c, &tile_[size_t(n) * h], 1);
    if (!f.range2.empty()) column_field(format_, format_.layout.range2, c, &tile2_[size_t(n) * h], 1);
    columns[n++] = m;
  }
  for (size_t r = 0; r < h; ++r) {
    uint32_t* row = &f.range[r * w];
    for (int k = 0; k < n; ++k) row[columns[k]] = tile_[size_t(k) * h + r];
  }
  if (!f.range2.empty()) {
    for (size_t r = 0; r < h; ++r) {
      uint32_t* row = &f.range2[r * w];
      for (int k = 0; k < n; ++k) row[columns[k]] = tile2_[size_t(k) * h + r];
    }
  }
}

// Emits the current frame and makes the pending one current.
void FrameAssembler::emit_current(std::vector<LidarFrame>& out) {
  current_->frame.complete = current_->missing == 0;
  ++(current_->frame.complete ? stats_.complete : stats_.partial);
  last_emitted_ = current_->frame.frame_id;
  out.push_back(std::move(current_->frame));
  current_ = std::move(pending_);
  pending_.reset();
}

void FrameAssembler::settle(std::vector<LidarFrame>& out) {
  for (;;) {
    if (current_ && current_->missing == 0) emit_current(out);
    else if (pending_ && (pending_->frame.packets >= kReorderWindow || pending_->missing == 0)) emit_current(out);
    else return;
  }
}

void FrameAssembler::finish(std::vector<LidarFrame>& out) {
  while (current_) emit_current(out);
}

}  // namespace hisc::ouster
