// hisc-pns-dump: decodes PN Studio / Axis Studio broadcast datagrams of one sender, in order, and prints as JSON
// what each gives, the frames and the reject counts: the same fields as common/vectors/pnstudio/datagrams.json, so
// the Python decoder's output compares field by field.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "io/error.hpp"
#include "mocap/pns_assembler.hpp"

using namespace hisc;
using namespace hisc::mocap;
using nlohmann::json;

namespace {

constexpr const char* kProgram = "hisc-pns-dump";
constexpr const char* kInputHelp =
    "INPUT: a text file of datagrams in hex, one per line (blank lines and lines starting with # are skipped; an\n"
    "empty datagram is the line '-'), or with --raw any file, taken as one datagram.";

std::string hex(const uint8_t* p, size_t n) {
  static const char* digits = "0123456789abcdef";
  std::string s(2 * n, '0');
  for (size_t i = 0; i < n; ++i) {
    s[2 * i] = digits[p[i] >> 4];
    s[2 * i + 1] = digits[p[i] & 15];
  }
  return s;
}

int nibble(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::vector<std::vector<uint8_t>> read_hex_lines(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw file_error(path, "cannot be read");
  std::vector<std::vector<uint8_t>> out;
  std::string line;
  for (size_t number = 1; std::getline(f, line); ++number) {
    while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<uint8_t> d;
    if (line != "-") {
      if (line.size() % 2) throw file_error(path, "line " + std::to_string(number) + ": odd number of hex digits");
      for (size_t i = 0; i < line.size(); i += 2) {
        const int hi = nibble(line[i]), lo = nibble(line[i + 1]);
        if (hi < 0 || lo < 0) throw file_error(path, "line " + std::to_string(number) + ": not hex");
        d.push_back(uint8_t(hi << 4 | lo));
      }
    }
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<uint8_t> read_raw(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw file_error(path, "cannot be read");
  return {std::istreambuf_iterator<char>(f), {}};
}

json number(float v) {
  if (std::isnan(v)) return std::signbit(v) ? "-nan" : "nan";
  if (std::isinf(v)) return v < 0 ? "-inf" : "inf";
  return double(v);
}

json frame_json(const PnsPacket& p) {
  const PnsHeader& h = p.header;
  json f;
  f["form"] = name(h.form);
  f["version"] = h.form == PnsForm::text ? json(nullptr)
                                         : json::array({h.version.major, h.version.minor, h.version.revision,
                                                        h.version.build});
  f["data_count"] = h.data_count;
  f["with_displacement"] = h.with_displacement ? json(*h.with_displacement) : json(nullptr);
  f["with_reference"] = h.with_reference ? json(*h.with_reference) : json(nullptr);
  f["avatar_index"] = h.avatar_index;
  f["avatar_name"] = h.avatar_name;
  f["frame_index"] = h.frame_index < 0 ? json(nullptr) : json(h.frame_index);
  json values = json::array();
  for (float v : p.values) values.push_back(number(v));
  f["values"] = std::move(values);
  f["values_hex"] = hex(reinterpret_cast<const uint8_t*>(p.values.data()), 4 * p.values.size());
  return f;
}

int fail(const std::string& what, int code) {
  std::cerr << kProgram << ": error: " << what << "\n";
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Decode PN Studio / Axis Studio BVH broadcast datagrams of one sender and print them as JSON.",
               kProgram};
  app.footer(kInputHelp);
  std::string input;
  bool raw = false;
  app.add_option("INPUT", input, "datagrams, one hex line each (see below)")->required();
  app.add_flag("--raw", raw, "INPUT is one binary datagram");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    return fail(e.what(), 2);
  }
  try {
    const auto datagrams = raw ? std::vector<std::vector<uint8_t>>{read_raw(input)} : read_hex_lines(input);
    PnsAssembler a;
    json results = json::array(), frames = json::array(), rejects = json::object();
    for (const auto& d : datagrams) {
      const PnsResult r = a.add(d.data(), d.size());
      if (r.status == PnsStatus::frame) {
        results.push_back("frame");
        frames.push_back(frame_json(a.frame()));
      } else {
        results.push_back(r.status == PnsStatus::pending ? "pending" : name(r.reason));
      }
    }
    for (size_t r = 1; r < kPnsRejectReasons; ++r)
      if (a.rejects()[r]) rejects[name(PnsReject(r))] = a.rejects()[r];
    const json out = {{"datagrams", datagrams.size()}, {"results", results}, {"frames", frames},
                      {"rejects", rejects}, {"pending", a.pending()}};
    std::cout << out.dump(1, ' ', false, json::error_handler_t::replace) << "\n";
  } catch (const Error& e) {
    return fail(e.what(), 2);
  }
  return 0;
}
