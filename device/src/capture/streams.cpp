#include "capture/streams.hpp"

namespace hisc::capture {

Streams make_streams(const CaptureConfig& config) {
  Streams s;
  s.all.push_back(std::make_unique<StreamHealth>(kLidarStream));
  s.all.push_back(std::make_unique<StreamHealth>(kImuStream));
  for (const auto& p : config.performers) {
    s.by_avatar[p.avatar_index] = int(s.all.size());
    s.all.push_back(std::make_unique<StreamHealth>("mocap/" + p.name));
  }
  s.other_mocap = int(s.all.size());
  s.all.push_back(std::make_unique<StreamHealth>(kOtherMocapStream));
  return s;
}

std::vector<std::string> Streams::names() const {
  std::vector<std::string> out;
  for (const auto& h : all) out.push_back(h->name);
  return out;
}

std::vector<StreamTotals> Streams::totals() const {
  std::vector<StreamTotals> out;
  for (const auto& h : all) out.push_back({h->name, h->count.load(), h->gaps.load(), h->drops.load()});
  return out;
}

}  // namespace hisc::capture
