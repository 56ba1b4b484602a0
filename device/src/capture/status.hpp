#pragma once
// The daemon's state as one report: JSON for `hisc-capture status` and GET /api/status, capture_status_t on LCM.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "capture/log_writer.hpp"
#include "capture/messages.hpp"
#include "capture/stream_health.hpp"

namespace hisc::capture {

struct StatusReport {
  WriterStatus writer;
  double elapsed_s = 0;
  std::vector<StreamSnapshot> streams;
  std::string message;  // "" when all is well
  int64_t sync_events = 0;
  std::string odometry_state;  // "" before the first pose
  std::string metadata_source;  // "" while there is no metadata
};

nlohmann::json status_json(const StatusReport& report);
SharedBytes encode_status(const StatusReport& report, const Stamp& stamp);

// What the control socket, the HTTP API and the button may do.
struct ControlHandlers {
  std::function<std::string()> start;  // "" on success, else why not
  std::function<void()> stop;
  std::function<nlohmann::json()> status;
};

}  // namespace hisc::capture
