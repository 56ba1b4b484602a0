#pragma once
// Which performer a PN Studio datagram belongs to, read from its header with device/src/mocap's parser; the pieces
// of a split frame carry no header and belong to the last first part from the same sender (docs/pnstudio.md).
#include <netinet/in.h>

#include <cstdint>
#include <string>
#include <unordered_map>

#include "capture/messages.hpp"

namespace hisc::capture {

enum class MocapForms { any, binary, text };
MocapForms mocap_forms_from_name(const std::string& name);  // "auto", "binary", "string"

struct MocapAttribution {
  MocapHeaderFields header;  // avatar_index -1 when neither the datagram nor an open frame names one
  bool continuation = false;
};

class MocapAttributor {
 public:
  explicit MocapAttributor(MocapForms forms = MocapForms::any) : forms_(forms) {}
  MocapAttribution classify(const sockaddr_in& from, const uint8_t* data, size_t size);

 private:
  struct OpenFrame {
    MocapHeaderFields header;
    int64_t remaining = 0;  // bytes of the frame still to come
  };
  MocapForms forms_;
  std::unordered_map<uint64_t, OpenFrame> open_;  // by sender address and port
};

}  // namespace hisc::capture
