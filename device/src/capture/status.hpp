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

namespace httplib {
class Server;
}

namespace hisc::capture {

struct StatusReport {
  WriterStatus writer;
  double elapsed_s = 0;
  std::vector<StreamSnapshot> streams;
  std::string message;  // "" when all is well
  nlohmann::json sync_events = nlohmann::json::array();  // LiveStatus::sync_events
  nlohmann::json odometry;     // LiveStatus::odometry: null before the first pose
  std::string metadata_source;  // "" while there is no metadata
};

nlohmann::json status_json(const StatusReport& report);
SharedBytes encode_status(const StatusReport& report, const Stamp& stamp);

// What the control socket, the HTTP API and the button may do.
struct ControlHandlers {
  std::function<std::string()> start;  // "" on success, else why not
  std::function<void()> stop;
  std::function<nlohmann::json()> status;
  std::function<void(httplib::Server&)> routes;  // more HTTP routes (the phone page's live feed), may be empty
};

}  // namespace hisc::capture
