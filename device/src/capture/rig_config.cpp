#include "capture/rig_config.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "io/error.hpp"
#include "ouster/json_fields.hpp"

namespace hisc::capture {

namespace {

using Json = nlohmann::json;
using ouster::Fields;

// Reads one key into `out` when present; wrong types and values fail with the key's full path.
class Section {
 public:
  Section(const std::string& source, const Json* json, const std::string& prefix)
      : fields_(source, json, prefix), source_(source), json_(json), prefix_(prefix) {
    if (json && !json->is_null() && !json->is_object()) throw Error(source + ": " + prefix + ": not an object");
  }
  Section child(const std::string& key) const {
    return Section(source_, fields_.find(key), fields_.path(key));
  }
  void text(const std::string& key, std::string& out, bool nullable = false) const {
    const Json* v = raw(key);
    if (v && v->is_null()) {
      if (!nullable) fields_.fail(key, "must not be null");
      out.clear();
      return;
    }
    if (auto t = fields_.text(key)) out = *t;
  }
  void integer(const std::string& key, int64_t& out, int64_t min, int64_t max) const {
    if (auto v = fields_.integer(key)) {
      if (*v < min || *v > max)
        fields_.fail(key, std::to_string(*v) + " is outside " + std::to_string(min) + ".." + std::to_string(max));
      out = *v;
    }
  }
  void integer(const std::string& key, int& out, int min, int max) const {
    int64_t v = out;
    integer(key, v, min, max);
    out = int(v);
  }
  void number(const std::string& key, double& out, double min_exclusive) const {
    if (auto v = fields_.number(key)) {
      if (!(*v > min_exclusive)) fields_.fail(key, "must be above " + std::to_string(min_exclusive));
      out = *v;
    }
  }
  void boolean(const std::string& key, bool& out) const {
    const Json* v = fields_.find(key);
    if (!v) return;
    if (!v->is_boolean()) fields_.fail(key, "not true or false");
    out = v->get<bool>();
  }
  const Json* raw(const std::string& key) const {
    if (!json_ || !json_->is_object()) return nullptr;
    auto it = json_->find(key);
    return it == json_->end() ? nullptr : &*it;
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const { fields_.fail(key, what); }

 private:
  Fields fields_;
  std::string source_;
  const Json* json_;
  std::string prefix_;
};

std::vector<Performer> parse_performers(const Json& rig, const std::string& path) {
  std::vector<Performer> out;
  auto it = rig.find("performers");
  if (it == rig.end()) return {{"wearer", 0}, {"second", 1}};
  if (!it->is_array()) throw Error(path + ": performers: not a list");
  for (size_t i = 0; i < it->size(); ++i) {
    const std::string key = "performers[" + std::to_string(i) + "]";
    const Json& p = (*it)[i];
    if (!p.is_object()) throw Error(path + ": " + key + ": not an object");
    Performer perf;
    Section s(path, &p, key);
    s.text("name", perf.name);
    s.integer("avatar_index", perf.avatar_index, 0, 1 << 30);
    if (perf.name.empty()) throw Error(path + ": " + key + ".name: missing or empty");
    for (const auto& other : out) {
      if (other.name == perf.name) throw Error(path + ": " + key + ".name: \"" + perf.name + "\" twice");
      if (other.avatar_index == perf.avatar_index)
        throw Error(path + ": " + key + ".avatar_index: " + std::to_string(perf.avatar_index) + " twice");
    }
    out.push_back(perf);
  }
  return out;
}

std::string resolve_beside(const std::string& file, const std::string& rig_path) {
  if (file.empty() || std::filesystem::path(file).is_absolute()) return file;
  return (std::filesystem::path(rig_path).parent_path() / file).string();
}

}  // namespace

CaptureConfig parse_rig(const Json& rig, const std::string& path) {
  if (!rig.is_object()) throw Error(path + ": not a JSON object");
  CaptureConfig c;
  c.rig_path = path;
  c.rig = rig;
  Section top(path, &rig, "");
  top.text("lidar_mode", c.lidar_mode);
  c.performers = parse_performers(rig, path);
  const Section mount = top.child("lidar_mount");
  mount.number("tilt_down_deg", c.lidar_tilt_down_deg, -90.0);
  if (c.lidar_tilt_down_deg >= 90.0) mount.fail("tilt_down_deg", "must be below 90");

  const Section cap = top.child("capture");
  const Section o = cap.child("ouster");
  o.text("host", c.ouster.host, true);
  o.boolean("configure", c.ouster.configure);
  o.number("http_timeout_s", c.ouster.http_timeout_s, 0.0);
  o.integer("http_retries", c.ouster.http_retries, 0, 100);
  o.text("metadata_file", c.ouster.metadata_file, true);
  c.ouster.metadata_file = resolve_beside(c.ouster.metadata_file, path);
  o.integer("lidar_port", c.ouster.lidar_port, 1, 65535);
  o.integer("imu_port", c.ouster.imu_port, 1, 65535);
  o.text("udp_dest", c.ouster.udp_dest);
  o.text("udp_profile_lidar", c.ouster.udp_profile_lidar);
  o.text("udp_profile_imu", c.ouster.udp_profile_imu);

  const Section pn = cap.child("pnstudio");
  pn.integer("port", c.pnstudio_port, 1, 65535);
  pn.text("form", c.pnstudio_form);
  if (c.pnstudio_form != "auto" && c.pnstudio_form != "binary" && c.pnstudio_form != "string")
    pn.fail("form", "\"" + c.pnstudio_form + "\" is not auto, binary or string");

  cap.text("bind_address", c.bind_address);
  cap.text("output_dir", c.output_dir);
  cap.text("lcm_url", c.lcm_url, true);
  cap.integer("rotate_bytes", c.rotate_bytes, 1 << 20, int64_t(1) << 50);
  cap.number("rotate_seconds", c.rotate_seconds, 0.0);
  cap.integer("min_free_bytes", c.min_free_bytes, 0, int64_t(1) << 50);
  cap.number("flush_interval_s", c.flush_interval_s, 0.0);
  if (c.flush_interval_s > 1.0) cap.fail("flush_interval_s", "must be at most 1 (data reaches the disk every second)");
  cap.number("metadata_repeat_s", c.metadata_repeat_s, 0.0);
  cap.integer("socket_buffer_bytes", c.socket_buffer_bytes, 65536, 1 << 30);
  cap.number("stream_timeout_s", c.stream_timeout_s, 0.0);
  cap.text("control_socket", c.control_socket, true);

  const Section h = cap.child("http");
  h.text("bind", c.http.bind);
  h.integer("port", c.http.port, 0, 65535);
  h.text("pairing_token", c.http.pairing_token);
  if (c.http.pairing_token.empty()) h.fail("pairing_token", "must not be empty");
  h.integer("max_request_bytes", c.http.max_request_bytes, 256, int64_t(1) << 30);
  h.text("static_dir", c.http.static_dir, true);
  c.http.static_dir = resolve_beside(c.http.static_dir, path);

  const Section b = cap.child("button");
  b.text("device", c.button.device, true);
  b.text("key", c.button.key);
  return c;
}

CaptureConfig load_rig(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw file_error(path, "cannot be opened");
  std::stringstream text;
  text << f.rdbuf();
  Json rig;
  try {
    rig = Json::parse(text.str());
  } catch (const Json::parse_error& e) {
    throw file_error(path, std::string("not valid JSON (") + e.what() + ")");
  }
  return parse_rig(rig, path);
}

const Performer* performer_of(const CaptureConfig& config, int64_t avatar_index) {
  for (const auto& p : config.performers)
    if (p.avatar_index == avatar_index) return &p;
  return nullptr;
}

}  // namespace hisc::capture
