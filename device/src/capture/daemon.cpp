#include "capture/daemon.hpp"

#include <cstdio>
#include <iostream>
#include <set>

#include "capture/clock.hpp"
#include "capture/mocap_attribution.hpp"
#include "capture/ouster_http.hpp"
#include "io/error.hpp"

namespace hisc::capture {

namespace {

constexpr int64_t kStatusPeriodNs = 1000000000;
constexpr int64_t kSensorRetryNs = 5000000000;  // between attempts to reach the sensor
constexpr int64_t kSensorLostNs = 5000000000;   // lidar silence after which the sensor is asked again

WriterConfig writer_config(const CaptureConfig& c, const Streams& streams) {
  WriterConfig w;
  w.output_dir = c.output_dir;
  w.limits.rotate_bytes = c.rotate_bytes;
  w.limits.rotate_ns = int64_t(c.rotate_seconds * 1e9);
  w.limits.metadata_repeat_ns = int64_t(c.metadata_repeat_s * 1e9);
  w.flush_ns = int64_t(c.flush_interval_s * 1e9);
  w.min_free_bytes = c.min_free_bytes;
  w.rig = c.rig;
  w.stream_names = streams.names();
  return w;
}

std::string seconds_text(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", s);
  return text;
}

}  // namespace

Daemon::Daemon(CaptureConfig config) : config_(std::move(config)), streams_(make_streams(config_)) {
  if (!config_.ouster.metadata_file.empty()) metadata_.set(read_metadata_file(config_.ouster.metadata_file));
  publisher_ = std::make_unique<Publisher>(config_.lcm_url);
  writer_ = std::make_unique<LogWriter>(writer_config(config_, streams_), [this] { return streams_.totals(); });
  sockets_.lidar = open_udp_socket(config_.bind_address, config_.ouster.lidar_port, config_.socket_buffer_bytes);
  sockets_.imu = open_udp_socket(config_.bind_address, config_.ouster.imu_port, config_.socket_buffer_bytes);
  sockets_.mocap = open_udp_socket(config_.bind_address, config_.pnstudio_port, config_.socket_buffer_bytes);
  if (sockets_.lidar.buffer_bytes < config_.socket_buffer_bytes)
    std::cerr << "hisc-capture: UDP receive buffer is " << sockets_.lidar.buffer_bytes << " bytes, not "
              << config_.socket_buffer_bytes << " (raise net.core.rmem_max or run with CAP_NET_ADMIN)" << std::endl;
  reported_dead_.assign(streams_.all.size(), false);
  if (config_.live_odometry) {
    LiveOdometryOptions odometry_options;
    odometry_options.tilt_down_deg = config_.lidar_tilt_down_deg;
    live_odometry_ = std::make_unique<LiveOdometry>(*this, live_map_, config_.performers, odometry_options);
    listeners_.push_back(live_odometry_->listener());
  }
  events_ = std::make_unique<EventStream>([this] { return status_json(status()); }, live_map_);
}

Daemon::~Daemon() { shutdown(); }

void Daemon::run() {
  if (live_odometry_) live_odometry_->start();
  receiver_ = std::make_unique<Receiver>(sockets_, streams_, *writer_, *publisher_, metadata_,
                                         mocap_forms_from_name(config_.pnstudio_form), listeners_);
  receiver_thread_ = std::thread([this] {
    try {
      receiver_->run();
    } catch (const Error& e) {
      std::cerr << "hisc-capture: " << e.what() << std::endl;
    }
  });
  status_thread_ = std::thread([this] { status_loop(); });
  if (!metadata_.get()) sensor_thread_ = std::thread([this] { sensor_loop(); });
  else sensor_thread_ = std::thread([] {});
}

void Daemon::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (quit_ && !receiver_thread_.joinable()) return;
    quit_ = true;
  }
  wake_.notify_all();
  events_->close();
  if (live_odometry_) live_odometry_->stop();
  // The receiver first: it logs what is still in the socket buffers before the session closes.
  if (receiver_) receiver_->stop();
  if (receiver_thread_.joinable()) receiver_thread_.join();
  if (writer_) writer_->stop("shutdown");
  for (auto* t : {&status_thread_, &sensor_thread_})
    if (t->joinable()) t->join();
}

bool Daemon::wait_for(int64_t ns) {
  std::unique_lock<std::mutex> lock(mutex_);
  wake_.wait_for(lock, std::chrono::nanoseconds(ns), [this] { return quit_; });
  return !quit_;
}

std::string Daemon::start_recording() { return writer_->start(metadata_.get()); }

void Daemon::stop_recording(const std::string& reason) { writer_->stop(reason); }

void Daemon::set_metadata(MetadataPtr m) {
  metadata_.set(m);
  writer_->set_metadata(m);
  const int64_t real = real_now_ns();
  publisher_->publish(kChannelMetadata,
                      encode_metadata({mono_now_ns(), real}, "ouster", m->serial, m->init_id, m->json_text));
}

void Daemon::set_sensor_problem(const std::string& problem) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (problem != sensor_problem_ && !problem.empty()) std::cerr << "hisc-capture: " << problem << std::endl;
  sensor_problem_ = problem;
}

void Daemon::sensor_loop() {
  bool configured = !config_.ouster.configure;
  int64_t last_init_id = -2;
  do {
    const auto lidar = snapshot(*streams_.all[size_t(streams_.lidar)], mono_now_ns(), kSensorLostNs);
    if (metadata_.get() && (lidar.alive || lidar.count == 0)) continue;  // have it, and the sensor has not gone
    try {
      if (!configured) {
        configure_sensor(config_.ouster, config_.lidar_mode);
        configured = true;
      }
      MetadataPtr m = fetch_metadata(config_.ouster);
      // A sensor that came back with a new initialization id restarted and lost an unsaved configuration.
      if (config_.ouster.configure && last_init_id != -2 && m->init_id != last_init_id) {
        configure_sensor(config_.ouster, config_.lidar_mode);
        m = fetch_metadata(config_.ouster);
      }
      last_init_id = m->init_id;
      if (!metadata_.get() || metadata_.get()->json_text != m->json_text) {
        set_metadata(m);
        std::cerr << "hisc-capture: ouster metadata from " << m->source << std::endl;
      }
      set_sensor_problem("");
    } catch (const Error& e) {
      set_sensor_problem(std::string("ouster: ") + e.what());
    }
  } while (wait_for(kSensorRetryNs));
}

StatusReport Daemon::status() {
  StatusReport r;
  r.writer = writer_->status();
  const int64_t now = mono_now_ns();
  if (r.writer.recording) r.elapsed_s = double(now - r.writer.start_mono_ns) * 1e-9;
  const int64_t timeout = int64_t(config_.stream_timeout_s * 1e9);
  std::vector<std::string> problems;
  if (!r.writer.message.empty()) problems.push_back(r.writer.message);
  std::lock_guard<std::mutex> lock(mutex_);
  if (!sensor_problem_.empty()) problems.push_back(sensor_problem_);
  std::string dead;
  for (size_t i = 0; i < streams_.all.size(); ++i) {
    r.streams.push_back(snapshot(*streams_.all[i], now, timeout));
    const auto& s = r.streams.back();
    if (!s.alive && int(i) != streams_.other_mocap)
      dead += (dead.empty() ? "" : ", ") + s.name + (s.count ? " (silent " + std::to_string(int((now - s.last_mono_ns) / 1000000000)) + " s)" : "");
  }
  if (!dead.empty()) problems.push_back("no data from " + dead);
  for (const auto& p : problems) r.message += (r.message.empty() ? "" : "; ") + p;
  r.sync_events = live_status_.sync_events();
  r.odometry = live_status_.odometry(now);
  if (auto m = metadata_.get()) r.metadata_source = m->source;
  return r;
}

void Daemon::status_loop() {
  do {
    const int64_t now = mono_now_ns();
    for (auto& s : streams_.all) update_rate(*s, now);
    const StatusReport r = status();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (size_t i = 0; i < r.streams.size(); ++i) {
        const bool dead = !r.streams[i].alive && r.streams[i].count > 0 && int(i) != streams_.other_mocap;
        if (dead != reported_dead_[i])
          std::cerr << "hisc-capture: " << r.streams[i].name
                    << (dead ? ": no datagram for " + seconds_text(config_.stream_timeout_s) + " s" : ": receiving again")
                    << std::endl;
        reported_dead_[i] = dead;
      }
    }
    publisher_->publish(kChannelStatus, encode_status(r, {now, real_now_ns()}));
  } while (wait_for(kStatusPeriodNs));
}

ControlHandlers Daemon::control_handlers() {
  return {[this] { return start_recording(); }, [this] { stop_recording("request"); },
          [this] { return status_json(status()); }, [this](httplib::Server& s) { events_->add_routes(s); }};
}

namespace {
// Queued events keep their channel by pointer: any other name is kept once here for the daemon's lifetime.
const char* interned(const std::string& name) {
  for (const char* known : {kChannelOdometry, kChannelSync, kChannelLidar, kChannelImu, kChannelMocap,
                            kChannelMetadata, kChannelStatus})
    if (name == known) return known;
  static std::mutex mutex;
  static std::set<std::string> names;
  std::lock_guard<std::mutex> lock(mutex);
  return names.insert(name).first->c_str();
}
}  // namespace

void Daemon::send(const char* channel_name, SharedBytes encoded, int64_t host_real_ns) {
  const std::string name = channel_name;
  const char* channel = interned(name);
  live_status_.on_message(name, *encoded, mono_now_ns());
  publisher_->publish(channel, encoded);
  writer_->push({channel, -1, host_real_ns / 1000, std::move(encoded)});
}

}  // namespace hisc::capture
