#include "replay/bvh_reader.hpp"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <utility>

#include "io/error.hpp"

namespace hisc::replay {

namespace {

struct Token {
  std::string text;
  size_t line;
};

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(std::move(line));
  }
  return lines;
}

std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(std::move(w));
  return out;
}

bool is_channel_name(const std::string& c) {
  static const char* names[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};
  return std::find(std::begin(names), std::end(names), c) != std::end(names);
}

// Parses a whole token as a double, as Python's float() does for the numbers a BVH file holds.
bool to_double(const std::string& s, double& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

class Hierarchy {
 public:
  Hierarchy(std::vector<Token> tokens, const std::string& path, BvhMotion& out)
      : t_(std::move(tokens)), path_(path), out_(out) {}

  void parse() {
    expect("HIERARCHY");
    while (i_ < t_.size()) {
      expect("ROOT");
      joint();
    }
    for (size_t a = 0; a < out_.joints.size(); ++a)
      for (size_t b = a + 1; b < out_.joints.size(); ++b)
        if (out_.joints[a] == out_.joints[b]) throw file_error(path_, "joint name '" + out_.joints[a] + "' is used twice");
  }

 private:
  Error error(const std::string& what, size_t line = 0) const {
    if (line == 0) line = t_.empty() ? 1 : t_[std::min(i_, t_.size() - 1)].line;
    return file_error(path_, "line " + std::to_string(line) + ": " + what);
  }
  const Token& next(const std::string& what) {
    if (i_ >= t_.size()) throw error("the file ends where " + what + " should be");
    return t_[i_++];
  }
  void expect(const std::string& word) {
    const Token& t = next("'" + word + "'");
    if (t.text != word) throw error("expected '" + word + "', found '" + t.text + "'", t.line);
  }
  void numbers(const std::string& what, int n) {
    for (int k = 0; k < n; ++k) {
      const Token& t = next(what);
      double v;
      if (!to_double(t.text, v)) throw error(what + ": '" + t.text + "' is not a number", t.line);
    }
  }
  void joint() {
    const size_t opened = t_[i_ - 1].line;
    const std::string name = next("a joint name").text;
    expect("{");
    const size_t me = out_.joints.size();
    out_.joints.push_back(name);
    out_.joint_channels.push_back(0);
    bool offset = false, end_site = false;
    for (;;) {
      if (i_ >= t_.size()) throw error("joint '" + name + "' (line " + std::to_string(opened) + ") is not closed");
      const Token& t = t_[i_++];
      if (t.text == "OFFSET") {
        numbers("OFFSET", 3);
        offset = true;
      } else if (t.text == "CHANNELS") {
        const Token& count = next("CHANNELS count");
        if (count.text.empty() || !std::all_of(count.text.begin(), count.text.end(), ::isdigit) || count.text.size() > 2)
          throw error("CHANNELS count: '" + count.text + "' is not a count", count.line);
        const size_t n = std::stoul(count.text);
        std::vector<std::string> chans;
        for (size_t k = 0; k < n; ++k) {
          const Token& c = next("channel " + std::to_string(k + 1) + " of " + std::to_string(n));
          if (!is_channel_name(c.text)) throw error("joint '" + name + "': unknown channel '" + c.text + "'", t.line);
          if (std::find(chans.begin(), chans.end(), c.text) != chans.end())
            throw error("joint '" + name + "': channel '" + c.text + "' named twice", t.line);
          chans.push_back(c.text);
        }
        out_.joint_channels[me] = n;
      } else if (t.text == "JOINT") {
        joint();
      } else if (t.text == "End") {
        expect("Site");
        expect("{");
        if (end_site) throw error("joint '" + name + "' has a second End Site", t.line);
        expect("OFFSET");
        numbers("End Site OFFSET", 3);
        expect("}");
        end_site = true;
      } else if (t.text == "}") {
        break;
      } else {
        throw error("joint '" + name + "': unexpected '" + t.text + "'", t.line);
      }
    }
    if (!offset) throw error("joint '" + name + "' (line " + std::to_string(opened) + ") has no OFFSET");
  }

  std::vector<Token> t_;
  size_t i_ = 0;
  const std::string& path_;
  BvhMotion& out_;
};

}  // namespace

bool BvhMotion::with_displacement() const {
  return std::all_of(joint_channels.begin(), joint_channels.end(), [](size_t n) { return n == 6; });
}

BvhMotion read_bvh(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw file_error(path, "cannot be read");
  std::ostringstream text;
  text << f.rdbuf();
  return parse_bvh(text.str(), path);
}

BvhMotion parse_bvh(const std::string& text, const std::string& path) {
  const std::vector<std::string> lines = split_lines(text);
  size_t motion = lines.size();
  for (size_t n = 0; n < lines.size() && motion == lines.size(); ++n) {
    const auto w = words(lines[n]);
    if (!w.empty() && w[0] == "MOTION") motion = n;
  }
  if (motion == lines.size()) throw file_error(path, "line " + std::to_string(lines.size()) + ": no MOTION section");

  BvhMotion out;
  std::vector<Token> tokens;
  for (size_t n = 0; n < motion; ++n)
    for (auto& w : words(lines[n])) tokens.push_back({std::move(w), n + 1});
  Hierarchy(std::move(tokens), path, out).parse();
  if (out.joints.empty()) throw file_error(path, "line " + std::to_string(motion + 1) + ": the hierarchy has no ROOT");
  for (size_t c : out.joint_channels) out.channels += c;

  std::vector<std::pair<size_t, std::vector<std::string>>> rows;  // (line number, words), blank lines skipped
  for (size_t n = motion + 1; n < lines.size(); ++n) {
    auto w = words(lines[n]);
    if (!w.empty()) rows.emplace_back(n + 1, std::move(w));
  }
  const auto at = [&](size_t line) { return "line " + std::to_string(line) + ": "; };
  if (rows.size() < 2 || rows[0].second[0] != "Frames:" || rows[1].second.size() < 2 ||
      rows[1].second[0] != "Frame" || rows[1].second[1] != "Time:")
    throw file_error(path, at(motion + 2) + "MOTION must be followed by 'Frames: N' and 'Frame Time: T'");
  const auto& frames_words = rows[0].second;
  if (frames_words.size() != 2 || frames_words[1].empty() ||
      !std::all_of(frames_words[1].begin(), frames_words[1].end(), ::isdigit) || frames_words[1].size() > 9)
    throw file_error(path, at(rows[0].first) + "'Frames:' needs one count");
  const auto& time_words = rows[1].second;
  double frame_time = 0.0;
  if (time_words.size() != 3 || !to_double(time_words[2], frame_time) || !(frame_time > 0))
    throw file_error(path, at(rows[1].first) + "'Frame Time:' needs one positive number of seconds");
  out.frames = std::stoul(frames_words[1]);
  out.frame_time_s = frame_time;
  if (rows.size() - 2 != out.frames)
    throw file_error(path, at(rows.size() > 2 ? rows.back().first : rows[1].first) + "'Frames: " +
                               std::to_string(out.frames) + "' (line " + std::to_string(rows[0].first) + ") but " +
                               std::to_string(rows.size() - 2) + " frame lines");
  out.values.reserve(out.frames * out.channels);
  for (size_t r = 2; r < rows.size(); ++r) {
    const auto& [line, values] = rows[r];
    if (values.size() != out.channels)
      throw file_error(path, at(line) + std::to_string(values.size()) + " values, the hierarchy has " +
                                 std::to_string(out.channels) + " channels");
    for (const std::string& v : values) {
      double d;
      if (!to_double(v, d)) throw file_error(path, at(line) + "'" + v + "' is not a number");
      out.values.push_back(static_cast<float>(d));  // via double, as numpy's float32 of Python's float
    }
  }
  return out;
}

}  // namespace hisc::replay
