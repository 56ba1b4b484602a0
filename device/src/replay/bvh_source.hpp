#pragma once
// A BVH file's frames as one performer's PN Studio binary broadcast: frame k at k x frame time, frame index k.
#include <cstdint>
#include <string>

#include "replay/bvh_reader.hpp"
#include "replay/outgoing.hpp"

namespace hisc::replay {

class BvhSource : public Source {
 public:
  BvhSource(const std::string& path, uint32_t avatar_index, std::string avatar_name);
  bool next(Outgoing& out) override;
  void rewind() override { next_frame_ = 0; }
  const BvhMotion& motion() const { return motion_; }

 private:
  BvhMotion motion_;
  uint32_t avatar_index_;
  std::string avatar_name_;
  size_t next_frame_ = 0;
};

}  // namespace hisc::replay
