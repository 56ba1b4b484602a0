#pragma once
// The phone page's live feed (issue 9): GET /api/events, server-sent events with `event: status` (the status JSON)
// at 5 Hz and `event: map` (the live map's changes since the last one sent to that client) at 1 Hz; and
// GET /api/map?since=VERSION, the polling fallback.
#include <atomic>
#include <functional>
#include <nlohmann/json.hpp>

#include "capture/live_map.hpp"

namespace httplib {
class Server;
}

namespace hisc::capture {

struct EventStreamOptions {
  int64_t status_period_ns = 200000000;
  int64_t map_period_ns = 1000000000;
};

class EventStream {
 public:
  EventStream(std::function<nlohmann::json()> status, const LiveMap& map, EventStreamOptions options = {})
      : status_(std::move(status)), map_(map), options_(options) {}
  // Adds the two routes; the server must not outlive this object.
  void add_routes(httplib::Server& server);
  // Ends every open stream (before the server stops).
  void close() { closing_ = true; }

 private:
  std::function<nlohmann::json()> status_;
  const LiveMap& map_;
  EventStreamOptions options_;
  std::atomic<bool> closing_{false};
};

// One server-sent event: `event: NAME`, the JSON on one data line, a blank line.
std::string sse_event(const char* name, const nlohmann::json& data);

}  // namespace hisc::capture
