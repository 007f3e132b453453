// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "restyle/core/skeleton.hpp"

namespace restyle {

// The local transform of joint `j` for one frame's channel vector: position
// channels replace the offset's components, rotation channels compose in
// their declared order (R = R(c0) R(c1) R(c2), angles in degrees).
Eigen::Matrix3d joint_rotation(const Joint& j, const double* frame);
Eigen::Vector3d joint_translation(const Joint& j, const double* frame);

// Global joint positions and rotations of one frame (forward kinematics).
// Allocates the two output vectors (sized to the joint count).
struct Pose {
  std::vector<Eigen::Vector3d> position;
  std::vector<Eigen::Matrix3d> rotation;
};
Pose forward_kinematics(const Skeleton& s, const double* frame);

// Euler angles (degrees) of rotation `r` for the given axis order (axes
// 0..2, intrinsic, R = R(a0) R(a1) R(a2)). Of the two solutions, the one
// nearest `hint` (degrees, same order) is returned, so series stay continuous.
Eigen::Vector3d euler_from_matrix(const Eigen::Matrix3d& r, const int axes[3],
                                  const Eigen::Vector3d& hint);
Eigen::Matrix3d matrix_from_euler(const Eigen::Vector3d& angles_deg, const int axes[3]);

// Heading split (DESIGN.md §Heading): R = R_up(heading) * R_rest, with the
// heading the rotation about the up axis that takes the joint's forward axis
// (its local `forward`, projected on the ground plane) to where it points.
// Style is learned and applied on R_rest; the input's heading is kept.
struct HeadingSplit {
  double heading_deg = 0;
  Eigen::Matrix3d rest = Eigen::Matrix3d::Identity();
};
HeadingSplit split_heading(const Eigen::Matrix3d& global, int up_axis,
                           const Eigen::Vector3d& forward_local);
Eigen::Matrix3d rotation_about(int axis, double angle_deg);

}  // namespace restyle
