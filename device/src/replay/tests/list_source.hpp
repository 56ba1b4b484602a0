#pragma once
// A recording held in memory: the tests' input, as a file source would read it.
#include <utility>
#include <vector>

#include "replay/outgoing.hpp"

namespace hisc::replay::test_support {

class ListSource : public Source {
 public:
  explicit ListSource(std::vector<Outgoing> items) : items_(std::move(items)) {}
  bool next(Outgoing& out) override {
    if (at_ >= items_.size()) return false;
    out = items_[at_++];
    return true;
  }
  void rewind() override { at_ = 0; }

 private:
  std::vector<Outgoing> items_;
  size_t at_ = 0;
};

}  // namespace hisc::replay::test_support
