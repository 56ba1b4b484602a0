#include "capture/sensor_metadata.hpp"

#include <fstream>
#include <sstream>

#include "io/error.hpp"

namespace hisc::capture {

MetadataPtr make_sensor_metadata(const std::string& json_text, const std::string& source) {
  auto m = std::make_shared<SensorMetadata>();
  m->json_text = json_text;
  m->source = source;
  try {
    m->info = ouster::parse_metadata(json_text, source);
    m->format = ouster::make_packet_format(*m->info);
    if (m->info->serial) m->serial = std::to_string(m->info->serial);
    if (m->info->init_id) m->init_id = m->info->init_id;
  } catch (const Error& e) {
    m->info.reset();
    m->format.reset();
    m->problem = e.what();
  }
  return m;
}

MetadataPtr read_metadata_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw file_error(path, "cannot be opened");
  std::stringstream text;
  text << f.rdbuf();
  auto m = make_sensor_metadata(text.str(), path);
  if (!m->info) throw Error(m->problem);
  return m;
}

}  // namespace hisc::capture
