#pragma once
// `hisc-capture start|stop|status` to the running daemon over a unix stream socket: one request line ("start",
// "stop" or "status"), one JSON answer line {"ok": bool, "status": {...}} or {"ok": false, "error": "..."}.
#include <atomic>
#include <string>
#include <thread>

#include "capture/status.hpp"

namespace hisc::capture {

class ControlServer {
 public:
  // Removes a stale socket file (no daemon answers on it); refuses when a daemon is already listening.
  // Throws hisc::Error naming the path.
  ControlServer(const std::string& path, ControlHandlers handlers);
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

 private:
  void run();
  void serve(int client);
  std::string path_;
  ControlHandlers handlers_;
  int fd_ = -1, wake_[2] = {-1, -1};
  std::thread thread_;
};

// The answer of one request (its JSON line). Throws hisc::Error when no daemon answers on `path`.
std::string control_request(const std::string& path, const std::string& command, double timeout_s = 30);

// The JSON line for a request: what both the socket and tests use.
std::string control_answer(const ControlHandlers& handlers, const std::string& command);

}  // namespace hisc::capture
