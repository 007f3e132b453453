// SPDX-License-Identifier: MIT
#include "restyle/core/kinematics.hpp"

#include <cmath>

#include "restyle/core/angles.hpp"

namespace restyle {
namespace {
constexpr double kRad = 3.14159265358979323846 / 180.0;
}

Eigen::Matrix3d rotation_about(int axis, double angle_deg) {
  const Eigen::Vector3d a = Eigen::Vector3d::Unit(axis);
  return Eigen::AngleAxisd(angle_deg * kRad, a).toRotationMatrix();
}

Eigen::Matrix3d joint_rotation(const Joint& j, const double* frame) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (size_t k = 0; k < j.channels.size(); ++k) {
    Channel c = j.channels[k];
    if (is_rotation(c)) r = r * rotation_about(channel_axis(c), frame[j.first_channel + k]);
  }
  return r;
}

Eigen::Vector3d joint_translation(const Joint& j, const double* frame) {
  Eigen::Vector3d t = j.offset;
  for (size_t k = 0; k < j.channels.size(); ++k) {
    Channel c = j.channels[k];
    if (!is_rotation(c)) t[channel_axis(c)] = frame[j.first_channel + k];
  }
  return t;
}

Pose forward_kinematics(const Skeleton& s, const double* frame) {
  Pose p;
  p.position.resize(s.joints.size());
  p.rotation.resize(s.joints.size());
  for (size_t i = 0; i < s.joints.size(); ++i) {
    const Joint& j = s.joints[i];
    Eigen::Matrix3d r = joint_rotation(j, frame);
    Eigen::Vector3d t = joint_translation(j, frame);
    if (j.parent < 0) {
      p.position[i] = t;
      p.rotation[i] = r;
    } else {
      const size_t q = static_cast<size_t>(j.parent);
      p.position[i] = p.position[q] + p.rotation[q] * t;
      p.rotation[i] = p.rotation[q] * r;
    }
  }
  return p;
}

Eigen::Matrix3d matrix_from_euler(const Eigen::Vector3d& a, const int axes[3]) {
  return rotation_about(axes[0], a[0]) * rotation_about(axes[1], a[1]) *
         rotation_about(axes[2], a[2]);
}

Eigen::Vector3d euler_from_matrix(const Eigen::Matrix3d& r, const int axes[3],
                                  const Eigen::Vector3d& hint) {
  // Intrinsic order (i, j, k), all different. With parity sign s = +1 for a
  // cyclic order (XYZ, YZX, ZXY) and -1 otherwise, the middle angle is
  // asin(s * R(i,k)); the others follow from the row and column of R.
  const int i = axes[0], j = axes[1], k = axes[2];
  const double s = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;
  const double sb = std::max(-1.0, std::min(1.0, s * r(i, k)));
  Eigen::Vector3d sol[2];
  const double b = std::asin(sb);
  const double cb = std::cos(b);
  if (cb > 1e-9) {
    const double a = std::atan2(-s * r(j, k), r(k, k));
    const double c = std::atan2(-s * r(i, j), r(i, i));
    sol[0] = Eigen::Vector3d(a, b, c) / kRad;
    sol[1] = Eigen::Vector3d(a / kRad + 180.0, 180.0 - b / kRad, c / kRad + 180.0);
  } else {
    // Gimbal lock: only a combination of the outer angles is defined; keep
    // the hint's first angle and solve the last from what remains.
    const double a = hint[0] * kRad;
    const Eigen::Matrix3d rk = rotation_about(j, -b / kRad) * rotation_about(i, -hint[0]) * r;
    const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
    const double c = std::atan2(rk(k2, k1), rk(k1, k1));
    sol[0] = Eigen::Vector3d(a / kRad, b / kRad, c / kRad);
    sol[1] = sol[0];
  }
  // Bring each angle to the branch nearest the hint, then keep the closer solution.
  double best = 1e300;
  Eigen::Vector3d out = sol[0];
  for (Eigen::Vector3d e : sol) {
    for (int q = 0; q < 3; ++q) e[q] = hint[q] + wrap_deg(e[q] - hint[q]);
    const double d = (e - hint).squaredNorm();
    if (d < best) {
      best = d;
      out = e;
    }
  }
  return out;
}

HeadingSplit split_heading(const Eigen::Matrix3d& global, int up_axis,
                           const Eigen::Vector3d& forward_local) {
  // Heading is the angle about `up` of the forward axis projected on the
  // ground plane. A rotation about axis u takes axis u+1 towards axis u+2
  // (Y-up: Z towards X), so the angle is measured from u+1 towards u+2.
  const Eigen::Vector3d f = global * forward_local;
  const int a = (up_axis + 1) % 3, b = (up_axis + 2) % 3;
  HeadingSplit out;
  out.heading_deg = std::atan2(f[b], f[a]) / kRad;
  out.rest = rotation_about(up_axis, -out.heading_deg) * global;
  return out;
}

}  // namespace restyle
