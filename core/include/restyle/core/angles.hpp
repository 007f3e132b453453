// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "restyle/core/motion.hpp"

namespace restyle {

// Wraps an angle difference into [-180, 180).
inline double wrap_deg(double a) {
  double r = std::fmod(a + 180.0, 360.0);
  if (r < 0) r += 360.0;
  return r - 180.0;
}
inline float wrap_deg(float a) {
  float r = std::fmod(a + 180.0f, 360.0f);
  if (r < 0) r += 360.0f;
  return r - 180.0f;
}

// Unwraps one angle series in place (degrees): every step between neighbours
// is taken on the short arc, as numpy.unwrap does (discontinuity 180).
void unwrap_deg(double* values, int count, int stride = 1);

// A copy of `m` with every rotation channel unwrapped along time.
MotionMatrix unwrap_rotations(const Motion& m);

// Circular mean of angles (degrees), each with a weight; result in [-180, 180).
// Returns `fallback` when the resultant vector vanishes.
double circular_mean_deg(const double* angles, int count, double fallback = 0.0);

// Columns of rotation channels, in frame order.
std::vector<int> rotation_columns(const Skeleton& s);

}  // namespace restyle
