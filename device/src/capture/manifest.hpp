#pragma once
// manifest.json of a session (docs/capture.md): rig, sensor metadata, start and stop, files, per-stream counts.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "capture/log_session.hpp"

namespace hisc::capture {

struct StreamTotals {
  std::string name;
  int64_t count = 0, gaps = 0, drops = 0;
};

struct ManifestStop {
  int64_t stop_real_ns = 0;  // 0 while recording: written as null
  std::string stop_reason;   // "" while recording
  std::string message;
};

nlohmann::json manifest_json(const LogSession& session, const nlohmann::json& rig,
                             const std::vector<StreamTotals>& streams, const ManifestStop& stop);

// Rewrites DIR/manifest.json atomically.
void write_manifest(const LogSession& session, const nlohmann::json& manifest);

}  // namespace hisc::capture
