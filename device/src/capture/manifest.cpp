#include "capture/manifest.hpp"

#include <filesystem>

#include "capture/atomic_file.hpp"

namespace hisc::capture {

using Json = nlohmann::json;

nlohmann::json manifest_json(const LogSession& session, const Json& rig, const std::vector<StreamTotals>& streams,
                             const ManifestStop& stop) {
  Json m;
  m["session"] = session.name();
  m["rig"] = rig;
  Json metadata = nullptr;
  if (session.metadata()) {
    metadata = Json::parse(session.metadata()->json_text, nullptr, false);
    if (metadata.is_discarded()) metadata = session.metadata()->json_text;  // kept as text when it is not JSON
  }
  m["sensor_metadata"] = metadata;
  m["start_real_ns"] = session.start_real_ns();
  m["stop_real_ns"] = stop.stop_real_ns ? Json(stop.stop_real_ns) : Json(nullptr);
  m["stop_reason"] = stop.stop_reason.empty() ? Json(nullptr) : Json(stop.stop_reason);
  m["message"] = stop.message;
  Json files = Json::array();
  for (const auto& f : session.files()) files.push_back({{"name", f.name}, {"bytes", f.bytes}, {"events", f.events}});
  m["files"] = files;
  Json s = Json::object();
  for (const auto& t : streams) s[t.name] = {{"count", t.count}, {"gaps", t.gaps}, {"drops", t.drops}};
  m["streams"] = s;
  return m;
}

void write_manifest(const LogSession& session, const Json& manifest) {
  write_file_atomically((std::filesystem::path(session.dir()) / "manifest.json").string(), manifest.dump(1) + "\n");
}

}  // namespace hisc::capture
