#pragma once
// Writes NumPy .npy files (format 1.0), so the C++ and Python dumps compare array by array.
#include <cstdint>
#include <string>
#include <vector>

namespace hisc::io {

template <typename T>
struct NpyType;
template <> struct NpyType<uint8_t> { static constexpr const char* descr = "|u1"; };
template <> struct NpyType<uint16_t> { static constexpr const char* descr = "<u2"; };
template <> struct NpyType<uint32_t> { static constexpr const char* descr = "<u4"; };
template <> struct NpyType<uint64_t> { static constexpr const char* descr = "<u8"; };
template <> struct NpyType<int64_t> { static constexpr const char* descr = "<i8"; };
template <> struct NpyType<float> { static constexpr const char* descr = "<f4"; };
template <> struct NpyType<double> { static constexpr const char* descr = "<f8"; };

void write_npy_raw(const std::string& path, const char* descr, const std::vector<size_t>& shape,
                   const void* data, size_t nbytes);

template <typename T>
void write_npy(const std::string& path, const std::vector<size_t>& shape, const std::vector<T>& values) {
  write_npy_raw(path, NpyType<T>::descr, shape, values.data(), values.size() * sizeof(T));
}

// numpy bool ('|b1'): one byte per value. std::vector<bool> packs bits, so it gets its own writer.
void write_npy_bool(const std::string& path, const std::vector<size_t>& shape, const std::vector<bool>& values);

// A 0-d array of unicode text, as numpy saves a Python str.
void write_npy_string(const std::string& path, const std::string& ascii_text);

}  // namespace hisc::io
