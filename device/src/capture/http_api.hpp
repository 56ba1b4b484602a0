#pragma once
// The HTTP control API for the phone page (cpp-httplib): GET /api/status; POST /api/start and /api/stop with the
// pairing token in X-Hisc-Token (403 JSON {"error"} otherwise); GET / and the page's files from one folder.
#include <memory>
#include <string>
#include <thread>

#include "capture/rig_config.hpp"
#include "capture/status.hpp"

namespace httplib {
class Server;
}

namespace hisc::capture {

// Constant-time comparison, so the answer time does not tell how much of a guess was right.
bool token_matches(const std::string& expected, const std::string& given);

// The folder of the phone page: the rig's http.static_dir, else <prefix>/share/hisc/web beside the executable,
// else the source tree's device/web. "" when none exists.
std::string find_static_dir(const std::string& configured, const std::string& executable);

class HttpApi {
 public:
  // Binds bind:port at once (throws hisc::Error naming them), serves from a thread.
  HttpApi(const HttpConfig& config, const std::string& static_dir, ControlHandlers handlers);
  ~HttpApi();
  HttpApi(const HttpApi&) = delete;
  HttpApi& operator=(const HttpApi&) = delete;
  int port() const { return port_; }

 private:
  std::unique_ptr<httplib::Server> server_;
  int port_ = 0;
  std::thread thread_;
};

}  // namespace hisc::capture
