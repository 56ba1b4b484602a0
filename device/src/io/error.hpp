#pragma once
// One exception type whose message is the one line a user sees: file, then what is wrong.
#include <stdexcept>
#include <string>

namespace hisc {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline Error file_error(const std::string& path, const std::string& what) {
  return Error(path + ": " + what);
}

}  // namespace hisc
