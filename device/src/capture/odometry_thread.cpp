#include "capture/odometry_thread.hpp"

#include <hiscmsg/odometry_pose_t.hpp>

#include <iostream>
#include <optional>

#include "capture/clock.hpp"
#include "io/error.hpp"
#include "mocap/pns_assembler.hpp"
#include "mocap/pns_frame.hpp"
#include "odometry/odometry.hpp"
#include "odometry/scan_builder.hpp"
#include "ouster/frame_assembler.hpp"
#include "ouster/imu_packet.hpp"
#include "sync/live_jump_detector.hpp"

namespace hisc::capture {

namespace {

constexpr int64_t kClockBackNs = 1000000000;  // a clock this far back is a new start, not reordering

hiscmsg::odometry_pose_t pose_message(const odometry::OdometryResult& r, int32_t skipped, int64_t mono_ns) {
  hiscmsg::odometry_pose_t m;
  m.host_mono_ns = mono_ns;
  m.sensor_time_ns = r.time_ns;
  m.frame_id = r.frame_id;
  const Eigen::Vector3d t = r.pose.translation();
  const Eigen::Quaterniond q(r.pose.rotation());
  for (int i = 0; i < 3; ++i) {
    m.position[i] = t[i];
    m.velocity[i] = r.velocity[i];
  }
  m.orientation[0] = q.w();
  m.orientation[1] = q.x();
  m.orientation[2] = q.y();
  m.orientation[3] = q.z();
  m.processing_ms = float(r.processing_ms);
  m.num_points = r.num_points;
  m.fitness = float(r.fitness);
  m.state = int8_t(r.state);
  m.skipped_scans = skipped;
  return m;
}

}  // namespace

// Everything the thread owns: rebuilt when the sensor's metadata changes (a new world frame).
struct LiveOdometry::Worker {
  MetadataPtr metadata;
  std::optional<ouster::FrameAssembler> assembler;
  std::optional<odometry::ScanBuilder> builder;
  std::optional<odometry::Odometry> odometry;
  sync::LiveJumpDetector lidar_jumps;
  std::map<int64_t, mocap::PnsAssembler> suits;           // by avatar index
  std::map<int64_t, sync::LiveJumpDetector> suit_jumps;
  std::map<int64_t, int64_t> suit_last_ns;
  std::vector<ouster::LidarFrame> frames;
  std::vector<ouster::ImuSample> imu;
  int32_t skipped = 0;  // since the last pose
  bool rebuilt = false;  // a new world frame: the live map starts again

  int64_t last_scan_ns = 0;
  int late_streak = 0;  // lidar packets in a row that the assembler took for late

  bool ready(const MetadataPtr& m, double tilt_down_deg) {
    if (!m || !m->info || !m->format) return false;
    if (m == metadata) return true;
    metadata = m;
    assembler.emplace(*m->format);
    odometry::ScanOptions scan;
    scan.mask.down = odometry::mount_down_direction(tilt_down_deg);
    builder.emplace(*m->info, scan);
    restart();
    return true;
  }
  void restart() {
    odometry.emplace(odometry::OdometryOptions{}, metadata->info->imu_to_sensor_transform.topLeftCorner<3, 3>());
    lidar_jumps = sync::LiveJumpDetector{};
    last_scan_ns = 0;
    rebuilt = true;
  }
};

LiveOdometry::LiveOdometry(MessageSink& sink, LiveMap& map, std::vector<Performer> performers,
                           LiveOdometryOptions options)
    : sink_(sink), map_(map), performers_(std::move(performers)), options_(options) {}

LiveOdometry::~LiveOdometry() { stop(); }

const Performer* LiveOdometry::performer_of(int64_t avatar_index) const {
  for (const auto& p : performers_)
    if (p.avatar_index == avatar_index) return &p;
  return nullptr;
}

PacketListener LiveOdometry::listener() {
  return [this](const SensorPacket& p) { enqueue(p); };
}

void LiveOdometry::enqueue(const SensorPacket& p) {
  if (!p.valid && p.kind != PacketKind::mocap) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopped_) return;
  // Behind by more than the queue holds: the odometry loses these packets (their scans are counted as skipped
  // when they come out partial); the log has them.
  if (queued_bytes_ + p.size > options_.max_queued_bytes) return;
  queue_.push_back({p.kind, std::vector<uint8_t>(p.data, p.data + p.size), p.host_mono_ns, p.metadata,
                    p.avatar_index});
  queued_bytes_ += p.size;
  queued_lidar_ += p.kind == PacketKind::lidar;
  ready_.notify_one();
}

void LiveOdometry::start() {
  thread_ = std::thread([this] {
    try {
      run();
    } catch (const std::exception& e) {
      std::cerr << "hisc-capture: odometry stopped: " << e.what() << std::endl;
    }
  });
}

void LiveOdometry::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    quit_ = stopped_ = true;
  }
  ready_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void LiveOdometry::run() {
  Worker w;
  for (;;) {
    Item item;
    int lidar_behind = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      ready_.wait(lock, [this] { return quit_ || !queue_.empty(); });
      if (quit_) return;
      item = std::move(queue_.front());
      queue_.pop_front();
      queued_bytes_ -= item.bytes.size();
      queued_lidar_ -= item.kind == PacketKind::lidar;
      lidar_behind = queued_lidar_;
    }
    if (item.kind == PacketKind::mocap) {
      auto& suit = w.suits[item.avatar_index];
      if (suit.add(item.bytes.data(), item.bytes.size()).status != mocap::PnsStatus::frame) continue;
      const auto frame = mocap::PnsFrame::of(suit.frame(), mocap::PnsSkeleton{});
      if (!frame) continue;
      const Performer* performer = performer_of(item.avatar_index);
      if (!performer) continue;
      // The suit's own clock: its frame counter (the older header has none: then the receive time).
      const int64_t index = suit.frame().header.frame_index;
      const int64_t t = index >= 0 ? index * options_.mocap_frame_ns : item.host_mono_ns;
      auto& jumps = w.suit_jumps[item.avatar_index];
      if (t < w.suit_last_ns[item.avatar_index] - kClockBackNs) jumps = sync::LiveJumpDetector{};
      w.suit_last_ns[item.avatar_index] = t;
      if (auto e = jumps.add(t, frame->hips_height_m()))
        sink_.send(kChannelSync, encode_message(sync::to_message(*e, performer->name, mono_now_ns())), real_now_ns());
      continue;
    }
    if (!w.ready(item.metadata, options_.tilt_down_deg)) continue;
    if (item.kind == PacketKind::imu) {
      w.imu.clear();
      ouster::parse_imu_samples(*w.metadata->format, item.bytes.data(), w.imu);
      for (const auto& s : w.imu) w.odometry->add_imu(int64_t(s.timestamp), s.accel, s.gyro);
      continue;
    }
    if (w.rebuilt) {
      map_.reset();
      w.rebuilt = false;
    }
    const int packets_per_frame =
        std::max(1, w.metadata->format->columns_per_frame / std::max(1, w.metadata->format->columns_per_packet));
    w.frames.clear();
    const uint64_t late = w.assembler->stats().late;
    w.assembler->add(item.bytes.data(), w.frames);
    // Frame ids went back (the sensor restarted with the same metadata, or a replay looped): the assembler takes
    // every packet for a late one, so after two frames of them the odometry starts again.
    w.late_streak = w.assembler->stats().late > late ? w.late_streak + 1 : 0;
    if (w.late_streak > 2 * packets_per_frame) {
      w.assembler.emplace(*w.metadata->format);
      w.restart();
      w.late_streak = 0;
    }
    for (auto& frame : w.frames) {
      // A whole frame more is already waiting: this one is skipped, so the odometry catches up.
      if (lidar_behind >= packets_per_frame) {
        ++w.skipped;
        w.assembler->recycle(std::move(frame));
        continue;
      }
      const odometry::Scan scan = w.builder->build(frame);
      w.assembler->recycle(std::move(frame));
      // The sensor's clock went back (it restarted, or a replay looped): a new start.
      if (scan.end_time_ns != 0 && scan.end_time_ns < w.last_scan_ns - kClockBackNs) {
        w.restart();
        map_.reset();
        w.rebuilt = false;
      }
      if (scan.end_time_ns != 0) w.last_scan_ns = scan.end_time_ns;
      const odometry::OdometryResult r = w.odometry->add_scan(scan);
      if (r.time_ns == 0) continue;
      sink_.send(kChannelOdometry, encode_message(pose_message(r, w.skipped, mono_now_ns())), real_now_ns());
      w.skipped = 0;
      if (r.state == odometry::TrackingState::initializing || r.state == odometry::TrackingState::lost) continue;
      map_.add_scan(scan.points, r.pose);
      if (auto e = w.lidar_jumps.add(r.time_ns, r.pose.translation().z()))
        sink_.send(kChannelSync, encode_message(sync::to_message(*e, "lidar", mono_now_ns())), real_now_ns());
    }
  }
}

}  // namespace hisc::capture
