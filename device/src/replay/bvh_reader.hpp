#pragma once
// The motion of a BVH file (Axis Studio exports, any skeleton) as the float32 channel values PN Studio broadcasts.
#include <cstddef>
#include <string>
#include <vector>

namespace hisc::replay {

struct BvhMotion {
  std::vector<std::string> joints;     // names in file order
  std::vector<size_t> joint_channels;  // channels of each joint
  size_t channels = 0;                 // per frame, all joints
  size_t frames = 0;
  double frame_time_s = 0.0;
  std::vector<float> values;           // frames x channels; each value rounded as float(double(text))

  const float* frame(size_t k) const { return values.data() + k * channels; }
  // Every joint with its 6 channels (position and rotation): PN Studio's "with displacement".
  bool with_displacement() const;
};

// Throws hisc::Error naming the file and the line for a malformed file.
BvhMotion read_bvh(const std::string& path);
BvhMotion parse_bvh(const std::string& text, const std::string& path);

}  // namespace hisc::replay
