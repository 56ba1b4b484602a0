#include "capture/event_stream.hpp"

#include <httplib.h>

#include <chrono>
#include <memory>
#include <thread>

#include "capture/clock.hpp"

namespace hisc::capture {

std::string sse_event(const char* name, const nlohmann::json& data) {
  // dump() escapes newlines, so the JSON is one data line.
  return std::string("event: ") + name + "\ndata: " + data.dump() + "\n\n";
}

void EventStream::add_routes(httplib::Server& server) {
  server.Get("/api/map", [this](const httplib::Request& req, httplib::Response& res) {
    int64_t since = 0;
    if (req.has_param("since")) {
      try {
        since = std::stoll(req.get_param_value("since"));
      } catch (const std::exception&) {
        res.status = 400;
        res.set_content(nlohmann::json{{"error", "since must be a map version (an integer)"}}.dump(),
                        "application/json");
        return;
      }
    }
    res.set_header("Cache-Control", "no-store");
    res.set_content(map_.json(since).dump(), "application/json");
  });

  server.Get("/api/events", [this](const httplib::Request&, httplib::Response& res) {
    struct Client {
      int64_t next_status_ns = 0, next_map_ns = 0;
      int64_t map_version = 0;
    };
    auto client = std::make_shared<Client>();
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Accel-Buffering", "no");
    res.set_chunked_content_provider("text/event-stream", [this, client](size_t, httplib::DataSink& sink) {
      // One event per call: cpp-httplib checks for its own shutdown between calls.
      const int64_t now = mono_now_ns();
      const int64_t next = std::min(client->next_status_ns, client->next_map_ns);
      if (next > now) std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<int64_t>(next - now, 100000000)));
      if (closing_ || !sink.is_writable()) return false;
      const int64_t t = mono_now_ns();
      std::string out;
      if (t >= client->next_status_ns) {
        out += sse_event("status", status_());
        client->next_status_ns = t + options_.status_period_ns;
      }
      if (t >= client->next_map_ns) {
        nlohmann::json m = map_.json(client->map_version);
        client->map_version = m["version"].get<int64_t>();
        out += sse_event("map", m);
        client->next_map_ns = t + options_.map_period_ns;
      }
      if (!out.empty() && !sink.write(out.data(), out.size())) return false;
      return true;
    });
  });
}

}  // namespace hisc::capture
