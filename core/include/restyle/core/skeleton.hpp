// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace restyle {

// One degree of freedom of a joint, as a BVH CHANNELS entry names it.
enum class Channel : std::uint8_t {
  kXposition,
  kYposition,
  kZposition,
  kXrotation,
  kYrotation,
  kZrotation,
};

// "Xrotation" etc.; the spelling BVH files use.
const char* channel_name(Channel c);
inline bool is_rotation(Channel c) { return c >= Channel::kXrotation; }
// 0, 1, 2 for X, Y, Z.
inline int channel_axis(Channel c) { return static_cast<int>(c) % 3; }

// A joint in file order. Its channels are listed in their declared order; the
// order of the rotation channels IS the joint's Euler rotation order (intrinsic:
// R = R(first) * R(second) * R(third)), and it may differ between joints.
struct Joint {
  std::string name;
  int parent = -1;                                   // index into Skeleton::joints, -1 for a root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // from the parent, in length units
  std::vector<Channel> channels;
  int first_channel = 0;      // index of channels[0] in a frame's channel vector
  bool has_end_site = false;  // an `End Site` hangs below this joint
  Eigen::Vector3d end_site = Eigen::Vector3d::Zero();
  // Index of the nth End Site child when a joint has more than one; kept so
  // that writing reproduces the file. Almost always zero or one entry.
  std::vector<Eigen::Vector3d> extra_end_sites;
};

// The layout of a frame: joints in file order (parents before children).
struct Skeleton {
  std::vector<Joint> joints;
  std::string length_unit = "cm";
  int up_axis = 1;  // 0 = X, 1 = Y, 2 = Z

  int channel_count() const;
  // -1 when absent.
  int find_joint(const std::string& name) const;
  // "Joint.Xrotation" for every channel in frame order.
  std::vector<std::string> channel_names() const;
  // The joint that owns frame channel `c`.
  int joint_of_channel(int c) const;
  Channel channel_at(int c) const;  // std::out_of_range for a channel no joint has
  // A hash of joint names, parents and channel layouts (not of offsets, so a
  // re-calibrated performer keeps the same layout id). FNV-1a, 64 bit.
  std::uint64_t layout_id() const;
};

}  // namespace restyle
