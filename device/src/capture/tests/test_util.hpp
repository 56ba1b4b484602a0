#pragma once
// A scratch folder per test process, and the repository's files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace hisc::capture::test {

inline std::string scratch(const std::string& name) {
  static const std::string root = testing::TempDir() + "hisc_capture_tests_" + std::to_string(getpid()) + "/";
  struct Cleanup {
    ~Cleanup() { std::filesystem::remove_all(root); }
  };
  static Cleanup cleanup;
  const std::string dir = root + name + "/";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

inline std::string repo(const std::string& relative) { return std::string(HISC_SOURCE_DIR) + "/" + relative; }

}  // namespace hisc::capture::test
