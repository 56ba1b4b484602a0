#pragma once
// One decoded frame read through its skeleton: where each joint's floats are, the root position (cm), each joint's
// rotation (degrees, in the skeleton's channel order: YXZ on PN Studio) and the hips height in metres (Y up).
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <optional>

#include "mocap/pns_datagram.hpp"

namespace hisc::mocap {

// What the sender was set to broadcast. A frame holds, in order: the reference bone (6 floats) when
// with_reference; then with displacement 6 floats per joint (position, rotation); without, 6 for the root and 3
// (rotation) for every other joint. Rotations are degrees in rotation_order (Axis's output setting, YXZ default).
struct PnsSkeleton {
  int joints = 59;
  bool with_displacement = true;
  bool with_reference = false;
  std::array<char, 3> rotation_order{'Y', 'X', 'Z'};

  size_t value_count() const;
};

class PnsFrame {
 public:
  // The view when the packet fits the skeleton: value count, and the flags where the header carries them (the text
  // form has none). nullopt otherwise: count such frames, do not use them. The packet must outlive the view.
  static std::optional<PnsFrame> of(const PnsPacket& packet, const PnsSkeleton& skeleton);

  const PnsSkeleton& skeleton() const { return skeleton_; }
  Eigen::Vector3f root_position_cm() const;
  // Rotation channels of a joint (0 = root) as sent: degrees, in channel order (Y, X, Z for YXZ).
  Eigen::Vector3f rotation_deg(int joint) const;
  // A joint's position channels (cm); only with displacement, or for the root.
  std::optional<Eigen::Vector3f> position_cm(int joint) const;
  // The reference bone: position (cm) then rotation (degrees), when sent.
  std::optional<Eigen::Matrix<float, 6, 1>> reference() const;
  // Root (hips) Y in metres, the height the live sync detector follows: in the world frame, so with a reference
  // bone (the hips' parent) its position and rotation are applied.
  double hips_height_m() const;

 private:
  PnsFrame(const float* values, const PnsSkeleton& s) : v_(values), skeleton_(s) {}
  size_t joint_offset(int joint) const;
  Eigen::Vector3f at(size_t i) const { return {v_[i], v_[i + 1], v_[i + 2]}; }

  const float* v_;
  PnsSkeleton skeleton_;
};

}  // namespace hisc::mocap
