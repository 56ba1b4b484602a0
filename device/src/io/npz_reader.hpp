#pragma once
// Reads NumPy .npy arrays and .npz archives (zip, stored or deflated), for checks against reference dumps.
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "io/datagram.hpp"

namespace hisc::io {

struct NpyArray {
  std::string descr;          // e.g. "<u4", "|b1", "<U7"
  std::vector<size_t> shape;  // () for a 0-d array
  Bytes data;                 // C order

  size_t size() const;  // number of elements
  template <typename T>
  std::vector<T> values() const {
    std::vector<T> out(data.size() / sizeof(T));
    std::memcpy(out.data(), data.data(), out.size() * sizeof(T));
    return out;
  }
  std::string text() const;  // a '<U' array of ASCII text, as numpy saves a str
};

NpyArray parse_npy(const Bytes& file, const std::string& name);
NpyArray read_npy(const std::string& path);
// Every member "NAME.npy" of the archive, by NAME.
std::map<std::string, NpyArray> read_npz(const std::string& path);

}  // namespace hisc::io
