#include "io/npz_reader.hpp"

#include <zlib.h>

#include <cctype>
#include <fstream>
#include <iterator>

#include "io/bytes.hpp"
#include "io/error.hpp"

namespace hisc::io {

namespace {

Bytes slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw file_error(path, "cannot be read");
  return {std::istreambuf_iterator<char>(f), {}};
}

// The quoted value after 'key': in a .npy header dict.
std::string header_value(const std::string& header, const std::string& key, const std::string& name) {
  const size_t k = header.find("'" + key + "'");
  if (k == std::string::npos) throw file_error(name, "npy header has no " + key);
  size_t v = header.find(':', k) + 1;
  while (v < header.size() && header[v] == ' ') ++v;
  const char close = header[v] == '(' ? ')' : header[v];
  const size_t end = header.find(close, v + 1);
  return header.substr(v + 1, end - v - 1);
}

Bytes inflate_raw(const uint8_t* data, size_t size, size_t expected, const std::string& name) {
  Bytes out(expected);
  z_stream z{};
  if (inflateInit2(&z, -MAX_WBITS) != Z_OK) throw file_error(name, "zlib init failed");
  z.next_in = const_cast<uint8_t*>(data);
  z.avail_in = uInt(size);
  z.next_out = out.data();
  z.avail_out = uInt(out.size());
  const int rc = inflate(&z, Z_FINISH);
  inflateEnd(&z);
  if (rc != Z_STREAM_END || z.total_out != expected) throw file_error(name, "damaged deflate data");
  return out;
}

}  // namespace

size_t NpyArray::size() const {
  size_t n = 1;
  for (size_t d : shape) n *= d;
  return n;
}

std::string NpyArray::text() const {
  std::string s;
  for (uint32_t c : values<uint32_t>())
    if (c) s.push_back(char(c));
  return s;
}

NpyArray parse_npy(const Bytes& f, const std::string& name) {
  if (f.size() < 10 || std::memcmp(f.data(), "\x93NUMPY", 6) != 0) throw file_error(name, "not an npy file");
  const bool v1 = f[6] == 1;
  const size_t len = v1 ? read_le<uint16_t>(&f[8]) : read_le<uint32_t>(&f[8]);
  const size_t start = (v1 ? 10 : 12) + len;
  if (f.size() < start) throw file_error(name, "truncated npy header");
  const std::string header(f.begin() + (v1 ? 10 : 12), f.begin() + long(start));
  if (header_value(header, "fortran_order", name).find("True") == 0) throw file_error(name, "Fortran order");
  NpyArray a;
  a.descr = header_value(header, "descr", name);
  const std::string dims = header_value(header, "shape", name);
  for (size_t i = 0; i < dims.size();) {
    if (!std::isdigit((unsigned char)dims[i])) {
      ++i;
      continue;
    }
    size_t used = 0;
    a.shape.push_back(std::stoull(dims.substr(i), &used));
    i += used;
  }
  a.data.assign(f.begin() + long(start), f.end());
  return a;
}

NpyArray read_npy(const std::string& path) { return parse_npy(slurp(path), path); }

std::map<std::string, NpyArray> read_npz(const std::string& path) {
  const Bytes z = slurp(path);
  // The end-of-central-directory record sits in the last 22 bytes (no archive comment from numpy).
  size_t eocd = z.size() >= 22 ? z.size() - 22 : 0;
  while (eocd > 0 && read_le<uint32_t>(&z[eocd]) != 0x06054b50) --eocd;
  if (z.size() < 22 || read_le<uint32_t>(&z[eocd]) != 0x06054b50) throw file_error(path, "not a zip archive");
  const size_t entries = read_le<uint16_t>(&z[eocd + 10]);
  size_t p = read_le<uint32_t>(&z[eocd + 16]);
  std::map<std::string, NpyArray> out;
  for (size_t e = 0; e < entries; ++e) {
    if (p + 46 > z.size() || read_le<uint32_t>(&z[p]) != 0x02014b50) throw file_error(path, "damaged zip directory");
    const uint16_t method = read_le<uint16_t>(&z[p + 10]);
    const size_t packed = read_le<uint32_t>(&z[p + 20]), unpacked = read_le<uint32_t>(&z[p + 24]);
    const size_t name_len = read_le<uint16_t>(&z[p + 28]), extra_len = read_le<uint16_t>(&z[p + 30]);
    const size_t comment_len = read_le<uint16_t>(&z[p + 32]), local = read_le<uint32_t>(&z[p + 42]);
    std::string name(z.begin() + long(p + 46), z.begin() + long(p + 46 + name_len));
    p += 46 + name_len + extra_len + comment_len;
    if (local + 30 > z.size()) throw file_error(path, "damaged zip entry " + name);
    const size_t data = local + 30 + read_le<uint16_t>(&z[local + 26]) + read_le<uint16_t>(&z[local + 28]);
    if (data + packed > z.size()) throw file_error(path, "truncated zip entry " + name);
    if (method != 0 && method != 8) throw file_error(path, "unsupported zip method in " + name);
    Bytes npy = method == 0 ? Bytes(z.begin() + long(data), z.begin() + long(data + packed))
                            : inflate_raw(&z[data], packed, unpacked, path + ":" + name);
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0) name.resize(name.size() - 4);
    out.emplace(name, parse_npy(npy, path + ":" + name));
  }
  return out;
}

}  // namespace hisc::io
