#pragma once
// Where the shared real data lives: $HISC_SHARED_DATA, or shared/data beside the repository.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace hisc::test {

inline std::string shared_data() {
  const char* env = std::getenv("HISC_SHARED_DATA");
  return env && *env ? env : HISC_SOURCE_DIR "/../shared/data";
}

inline std::string ouster_pcaps() { return shared_data() + "/ouster/pcaps/"; }
inline std::string ouster_metadata() { return shared_data() + "/ouster/metadata/"; }
inline std::string ouster_reference() { return shared_data() + "/ouster/reference/"; }

// A folder of this test process for the files it writes, removed when the process ends.
inline const std::string& scratch_dir() {
  struct Dir {
    std::string path = testing::TempDir() + "hisc_device_tests_" + std::to_string(getpid()) + "/";
    Dir() { std::filesystem::create_directories(path); }
    ~Dir() { std::filesystem::remove_all(path); }
  };
  static const Dir dir;
  return dir.path;
}

}  // namespace hisc::test
