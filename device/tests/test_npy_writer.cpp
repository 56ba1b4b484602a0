#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>

#include "io/npy_writer.hpp"
#include "io/npz_reader.hpp"

namespace {
std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}
}  // namespace

TEST(NpyWriter, HeaderIsAlignedAndDescribesShape) {
  const std::string path = testing::TempDir() + "/a.npy";
  hisc::io::write_npy<uint16_t>(path, {2, 3}, {1, 2, 3, 4, 5, 6});
  const std::string s = slurp(path);
  ASSERT_GE(s.size(), 10u);
  EXPECT_EQ(s.substr(0, 6), "\x93NUMPY");
  const size_t header_len = uint8_t(s[8]) | uint8_t(s[9]) << 8;
  EXPECT_EQ((10 + header_len) % 64, 0u);
  EXPECT_NE(s.find("'shape': (2, 3)"), std::string::npos);
  EXPECT_NE(s.find("'descr': '<u2'"), std::string::npos);
  EXPECT_EQ(s.size(), 10 + header_len + 12);
  std::remove(path.c_str());
}

TEST(NpyWriter, OneDimensionalShapeHasTrailingComma) {
  const std::string path = testing::TempDir() + "/b.npy";
  hisc::io::write_npy<double>(path, {0}, {});
  EXPECT_NE(slurp(path).find("'shape': (0,)"), std::string::npos);
  std::remove(path.c_str());
}

TEST(NpyWriter, BoolArraysReadBack) {
  const std::string path = testing::TempDir() + "c.npy";
  hisc::io::write_npy_bool(path, {3}, {true, false, true});
  const auto a = hisc::io::read_npy(path);
  EXPECT_EQ(a.descr, "|b1");
  EXPECT_EQ(a.shape, std::vector<size_t>{3});
  EXPECT_EQ(a.data, (hisc::io::Bytes{1, 0, 1}));
  hisc::io::write_npy_string(path, "1024x10");
  EXPECT_EQ(hisc::io::read_npy(path).text(), "1024x10");
  std::remove(path.c_str());
}
