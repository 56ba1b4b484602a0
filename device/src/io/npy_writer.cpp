#include "io/npy_writer.hpp"

#include <fstream>
#include <algorithm>

#include "io/error.hpp"

namespace hisc::io {

void write_npy_raw(const std::string& path, const char* descr, const std::vector<size_t>& shape,
                   const void* data, size_t nbytes) {
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) dims += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) dims += ",";
  std::string header = "{'descr': '" + std::string(descr) + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  // Pad so that the data starts on a 64-byte boundary, header ends with a newline.
  const size_t preamble = 10;
  const size_t total = ((preamble + header.size() + 1 + 63) / 64) * 64;
  header.append(total - preamble - header.size() - 1, ' ');
  header.push_back('\n');

  std::ofstream f(path, std::ios::binary);
  if (!f) throw file_error(path, "cannot be written");
  const uint16_t hlen = static_cast<uint16_t>(header.size());
  f.write("\x93NUMPY\x01\x00", 8);
  f.put(char(hlen & 0xff));
  f.put(char(hlen >> 8));
  f.write(header.data(), std::streamsize(header.size()));
  f.write(static_cast<const char*>(data), std::streamsize(nbytes));
  if (!f) throw file_error(path, "write failed");
}

void write_npy_bool(const std::string& path, const std::vector<size_t>& shape, const std::vector<bool>& values) {
  const std::vector<uint8_t> bytes(values.begin(), values.end());
  write_npy_raw(path, "|b1", shape, bytes.data(), bytes.size());
}

void write_npy_string(const std::string& path, const std::string& text) {
  // numpy stores str as UCS-4: one little-endian uint32 per character.
  std::vector<uint32_t> ucs4(text.begin(), text.end());
  const std::string descr = "<U" + std::to_string(std::max<size_t>(1, text.size()));
  if (ucs4.empty()) ucs4.push_back(0);
  write_npy_raw(path, descr.c_str(), {}, ucs4.data(), ucs4.size() * 4);
}

}  // namespace hisc::io
