#include "capture/ouster_http.hpp"

#include <arpa/inet.h>
#include <httplib.h>
#include <netdb.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <nlohmann/json.hpp>
#include <thread>

#include "io/error.hpp"

namespace hisc::capture {

namespace {

constexpr const char* kConfigPath = "/api/v1/sensor/config";
constexpr const char* kMetadataPath = "/api/v1/sensor/metadata";
constexpr auto kRetryPause = std::chrono::milliseconds(500);

void set_timeouts(httplib::Client& client, double timeout_s) {
  const auto us = std::chrono::microseconds(int64_t(timeout_s * 1e6));
  client.set_connection_timeout(us);
  client.set_read_timeout(us);
  client.set_write_timeout(us);
}

std::string describe(const httplib::Result& r) {
  if (!r) return "no answer (" + httplib::to_string(r.error()) + ")";
  return "HTTP " + std::to_string(r->status) + (r->body.empty() ? "" : ": " + r->body.substr(0, 200));
}

// The host part of an http://HOST[:PORT][/...] URL.
std::string url_host(const std::string& url) {
  std::string rest = url.rfind("http://", 0) == 0 ? url.substr(7) : url;
  rest = rest.substr(0, rest.find('/'));
  if (!rest.empty() && rest[0] == '[') return rest.substr(1, rest.find(']') - 1);
  return rest.substr(0, rest.find(':'));
}

bool initializing(const std::string& body) {
  const auto j = nlohmann::json::parse(body, nullptr, false);
  if (!j.is_object()) return false;
  const auto info = j.find("sensor_info");
  const auto& section = info != j.end() && info->is_object() ? *info : j;
  const auto status = section.find("status");
  return status != section.end() && status->is_string() && *status == "INITIALIZING";
}

}  // namespace

std::string ouster_base_url(const OusterConfig& c) {
  if (!c.http_url.empty()) return c.http_url;
  return c.host.empty() ? "" : "http://" + c.host;
}

std::string local_address_towards(const std::string& host) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), "80", &hints, &found) != 0 || !found)
    throw Error("ouster host " + host + ": cannot be resolved");
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  // Connecting a UDP socket sends nothing; it only picks the route and so the local address.
  const bool ok = fd >= 0 && connect(fd, found->ai_addr, found->ai_addrlen) == 0;
  freeaddrinfo(found);
  sockaddr_in local{};
  socklen_t len = sizeof local;
  if (!ok || getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len) != 0) {
    if (fd >= 0) close(fd);
    throw Error("ouster host " + host + ": no route to it");
  }
  close(fd);
  char text[INET_ADDRSTRLEN];
  inet_ntop(AF_INET, &local.sin_addr, text, sizeof text);
  return text;
}

std::string sensor_config_body(const OusterConfig& c, const std::string& lidar_mode, const std::string& udp_dest) {
  const nlohmann::json body = {{"lidar_mode", lidar_mode},
                               {"udp_dest", udp_dest},
                               {"udp_port_lidar", c.lidar_port},
                               {"udp_port_imu", c.imu_port},
                               {"udp_profile_lidar", c.udp_profile_lidar},
                               {"udp_profile_imu", c.udp_profile_imu},
                               {"operating_mode", "NORMAL"}};
  return body.dump();
}

namespace {
std::string require_base(const OusterConfig& c) {
  const std::string base = ouster_base_url(c);
  if (base.empty()) throw Error("ouster: no host and no metadata file in the rig");
  return base;
}
}  // namespace

void configure_sensor(const OusterConfig& c, const std::string& lidar_mode) {
  const std::string base = require_base(c);
  httplib::Client client(base);
  set_timeouts(client, c.http_timeout_s);
  const std::string dest = c.udp_dest == "auto" ? local_address_towards(url_host(base)) : c.udp_dest;
  const std::string body = sensor_config_body(c, lidar_mode, dest);
  std::string last;
  for (int i = 0; i < 1 + c.http_retries; ++i) {
    if (i) std::this_thread::sleep_for(kRetryPause);
    const auto r = client.Post(kConfigPath, body, "application/json");
    if (r && r->status >= 200 && r->status < 300) return;
    last = describe(r);
  }
  throw Error(base + kConfigPath + ": " + last);
}

MetadataPtr fetch_metadata(const OusterConfig& c) {
  const std::string base = require_base(c);
  httplib::Client client(base);
  set_timeouts(client, c.http_timeout_s);
  const int attempts = 1 + c.http_retries;
  std::string last;
  for (int i = 0; i < attempts; ++i) {
    if (i) std::this_thread::sleep_for(kRetryPause);
    const auto r = client.Get(kMetadataPath);
    last = describe(r);
    if (!r || r->status != 200) continue;
    if (initializing(r->body)) {
      last = "the sensor is still INITIALIZING";
      continue;
    }
    auto metadata = make_sensor_metadata(r->body, base + kMetadataPath);
    if (!metadata->info) throw Error(metadata->problem);
    return metadata;
  }
  throw Error(base + kMetadataPath + ": " + last);
}

}  // namespace hisc::capture
