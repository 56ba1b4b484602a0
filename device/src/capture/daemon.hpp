#pragma once
// The capture daemon's parts wired together: sockets, writer, publisher, receiver, the sensor link and the status
// loop. Controls (socket, HTTP, button) reach it through control_handlers().
#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "capture/event_stream.hpp"
#include "capture/live_map.hpp"
#include "capture/live_status.hpp"
#include "capture/log_writer.hpp"
#include "capture/metadata_holder.hpp"
#include "capture/odometry_seam.hpp"
#include "capture/odometry_thread.hpp"
#include "capture/publisher.hpp"
#include "capture/receiver.hpp"
#include "capture/rig_config.hpp"
#include "capture/status.hpp"
#include "capture/streams.hpp"

namespace hisc::capture {

class Daemon : public MessageSink {
 public:
  // Binds the UDP sockets, sets up LCM and the writer; reads a metadata file when one is named. Throws hisc::Error.
  explicit Daemon(CaptureConfig config);
  ~Daemon() override;

  // Before run(): the odometry seam.
  void add_packet_listener(PacketListener listener) { listeners_.push_back(std::move(listener)); }
  // Starts the receiving, status and sensor threads.
  void run();
  // Stops recording ("shutdown") and every thread.
  void shutdown();

  std::string start_recording();
  void stop_recording(const std::string& reason = "request");
  StatusReport status();
  ControlHandlers control_handlers();
  MetadataPtr metadata() const { return metadata_.get(); }
  const CaptureConfig& config() const { return config_; }

  void send(const char* channel, SharedBytes encoded, int64_t host_real_ns) override;

 private:
  void status_loop();
  void sensor_loop();
  void set_metadata(MetadataPtr m);
  void set_sensor_problem(const std::string& problem);
  bool wait_for(int64_t ns);  // false when shutting down

  CaptureConfig config_;
  Streams streams_;
  MetadataHolder metadata_;
  std::unique_ptr<Publisher> publisher_;
  std::unique_ptr<LogWriter> writer_;
  std::unique_ptr<Receiver> receiver_;
  std::vector<PacketListener> listeners_;
  ReceiverSockets sockets_;
  // The live parts (issue 6 and 9): odometry and sync jumps on their own thread, the phone's map and feed.
  LiveStatus live_status_;
  LiveMap live_map_;
  std::unique_ptr<LiveOdometry> live_odometry_;
  std::unique_ptr<EventStream> events_;

  std::mutex mutex_;  // the fields below
  std::condition_variable wake_;
  bool quit_ = false;
  std::string sensor_problem_;
  std::vector<bool> reported_dead_;

  std::thread receiver_thread_, status_thread_, sensor_thread_;
};

}  // namespace hisc::capture
