#include "capture/http_api.hpp"

#include <httplib.h>

#include <filesystem>

#include "io/error.hpp"

namespace hisc::capture {

namespace fs = std::filesystem;

bool token_matches(const std::string& expected, const std::string& given) {
  unsigned char diff = expected.size() == given.size() ? 0 : 1;
  for (size_t i = 0; i < given.size(); ++i) diff |= uint8_t(given[i] ^ expected[i % std::max<size_t>(1, expected.size())]);
  return diff == 0 && !expected.empty();
}

std::string find_static_dir(const std::string& configured, const std::string& executable) {
  if (!configured.empty()) return fs::is_directory(configured) ? configured : "";
  std::error_code ec;
  const fs::path exe = fs::weakly_canonical(executable, ec);
  const fs::path bin = exe.parent_path();
  for (const fs::path& candidate : {bin.parent_path() / "share" / "hisc" / "web",
                                    fs::path(HISC_SOURCE_WEB_DIR)})
    if (fs::is_directory(candidate, ec)) return candidate.string();
  return "";
}

namespace {

void reply(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void guarded(const HttpConfig& config, const httplib::Request& req, httplib::Response& res,
             const std::function<void()>& action) {
  if (!req.has_header("X-Hisc-Token")) return reply(res, 403, {{"error", "missing X-Hisc-Token header"}});
  if (!token_matches(config.pairing_token, req.get_header_value("X-Hisc-Token")))
    return reply(res, 403, {{"error", "wrong pairing token"}});
  action();
}

}  // namespace

HttpApi::HttpApi(const HttpConfig& config, const std::string& static_dir, ControlHandlers handlers)
    : server_(std::make_unique<httplib::Server>()) {
  auto& s = *server_;
  s.set_payload_max_length(size_t(config.max_request_bytes));
  s.set_read_timeout(5, 0);
  s.set_write_timeout(5, 0);
  s.Get("/api/status", [handlers](const httplib::Request&, httplib::Response& res) {
    reply(res, 200, handlers.status());
  });
  s.Post("/api/start", [config, handlers](const httplib::Request& req, httplib::Response& res) {
    guarded(config, req, res, [&] {
      const std::string why = handlers.start();
      if (why.empty()) return reply(res, 200, handlers.status());
      nlohmann::json body = handlers.status();
      body["error"] = why;
      reply(res, 409, body);
    });
  });
  s.Post("/api/stop", [config, handlers](const httplib::Request& req, httplib::Response& res) {
    guarded(config, req, res, [&] {
      handlers.stop();
      reply(res, 200, handlers.status());
    });
  });
  if (handlers.routes) handlers.routes(s);
  // httplib's mount point refuses paths that climb out of the folder ("..") and serves index.html for "/".
  if (!static_dir.empty() && !s.set_mount_point("/", static_dir))
    throw file_error(static_dir, "cannot be served as the phone page");
  s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (res.body.empty()) reply(res, res.status, {{"error", "HTTP " + std::to_string(res.status) + " for " + req.path}});
  });
  if (!s.bind_to_port(config.bind, config.port))
    throw Error("HTTP API: cannot listen on " + config.bind + ":" + std::to_string(config.port));
  port_ = config.port;
  thread_ = std::thread([this] { server_->listen_after_bind(); });
}

HttpApi::~HttpApi() {
  server_->stop();
  if (thread_.joinable()) thread_.join();
}

}  // namespace hisc::capture
