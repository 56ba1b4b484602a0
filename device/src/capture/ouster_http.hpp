#pragma once
// The Ouster sensor's HTTP API (firmware 2.x and 3.x), the two calls the daemon needs (docs/capture.md):
// POST /api/v1/sensor/config with the rig's lidar mode, UDP destination, ports and profiles (the sensor
// reinitializes), then GET /api/v1/sensor/metadata, polled while the sensor reports INITIALIZING.
#include <string>

#include "capture/rig_config.hpp"
#include "capture/sensor_metadata.hpp"

namespace hisc::capture {

// "http://HOST" unless the rig (or --ouster-http) names a URL; "" when there is no sensor to talk to.
std::string ouster_base_url(const OusterConfig& config);

// The local IPv4 address on the route to `host` (the "auto" UDP destination). Throws hisc::Error.
std::string local_address_towards(const std::string& host);

// The JSON body of the configuration request.
std::string sensor_config_body(const OusterConfig& config, const std::string& lidar_mode, const std::string& udp_dest);

// Each request with the rig's timeout and retries; throws hisc::Error "URL: what went wrong".
// POST of the configuration (the sensor then reinitializes, so it is sent once, not on every retry of the metadata).
void configure_sensor(const OusterConfig& config, const std::string& lidar_mode);
// GET of the metadata, which must parse.
MetadataPtr fetch_metadata(const OusterConfig& config);

}  // namespace hisc::capture
