#include "mocap/pns_frame.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <string>

namespace hisc::mocap {

size_t PnsSkeleton::value_count() const {
  if (joints < 1) return 0;
  const size_t ref = with_reference ? 6 : 0;
  return ref + (with_displacement ? 6 * size_t(joints) : 6 + 3 * size_t(joints - 1));
}

std::optional<PnsFrame> PnsFrame::of(const PnsPacket& p, const PnsSkeleton& s) {
  const PnsHeader& h = p.header;
  if (s.joints < 1 || p.values.size() != s.value_count() || h.data_count != p.values.size()) return std::nullopt;
  if (h.with_displacement && *h.with_displacement != s.with_displacement) return std::nullopt;
  if (h.with_reference && *h.with_reference != s.with_reference) return std::nullopt;
  return PnsFrame(p.values.data(), s);
}

size_t PnsFrame::joint_offset(int joint) const {
  if (joint < 0 || joint >= skeleton_.joints)
    throw std::out_of_range("PN frame: joint " + std::to_string(joint) + " of " + std::to_string(skeleton_.joints));
  const size_t ref = skeleton_.with_reference ? 6 : 0;
  if (skeleton_.with_displacement || joint == 0) return ref + 6 * size_t(joint);
  return ref + 6 + 3 * size_t(joint - 1);  // rotation only
}

Eigen::Vector3f PnsFrame::root_position_cm() const { return at(joint_offset(0)); }

Eigen::Vector3f PnsFrame::rotation_deg(int joint) const {
  const size_t o = joint_offset(joint);
  return at(skeleton_.with_displacement || joint == 0 ? o + 3 : o);
}

std::optional<Eigen::Vector3f> PnsFrame::position_cm(int joint) const {
  const size_t o = joint_offset(joint);
  if (!skeleton_.with_displacement && joint != 0) return std::nullopt;
  return at(o);
}

double PnsFrame::hips_height_m() const {
  const Eigen::Vector3d hips = root_position_cm().cast<double>();
  if (!skeleton_.with_reference) return hips.y() / 100.0;
  // Intrinsic rotations in channel order: YXZ is R = Ry Rx Rz.
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (int k = 0; k < 3; ++k) {
    const char a = skeleton_.rotation_order[size_t(k)];
    const Eigen::Vector3d axis = a == 'X' ? Eigen::Vector3d::UnitX() : a == 'Y' ? Eigen::Vector3d::UnitY()
                                                                                 : Eigen::Vector3d::UnitZ();
    r = r * Eigen::AngleAxisd(double(v_[3 + k]) * M_PI / 180.0, axis).toRotationMatrix();
  }
  const Eigen::Vector3d ref(v_[0], v_[1], v_[2]);
  return (ref + r * hips).y() / 100.0;
}

std::optional<Eigen::Matrix<float, 6, 1>> PnsFrame::reference() const {
  if (!skeleton_.with_reference) return std::nullopt;
  Eigen::Matrix<float, 6, 1> r;
  for (int i = 0; i < 6; ++i) r[i] = v_[i];
  return r;
}

}  // namespace hisc::mocap
