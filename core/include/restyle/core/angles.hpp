// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "restyle/core/motion.hpp"

namespace restyle {

// Wraps an angle difference into [-180, 180): fmod(a + 180, 360), moved up a
// turn when negative, minus 180. Within two turns of the range the same
// result is had without fmod (the live filter's hot path, docs/BENCHMARKS.md),
// bit for bit: fmod(r, 360) is r itself for |r| < 360, and r -/+ 360 one turn
// further out, where that subtraction is exact (Sterbenz).
template <typename T>
inline T wrap_deg_impl(T a) {
  T r = a + T(180);
  if (r >= T(0) && r < T(360)) return r - T(180);
  if (r >= T(360) && r < T(720)) return (r - T(360)) - T(180);
  if (r < T(0) && r > T(-720)) {
    if (r <= T(-360)) r += T(360);  // exact; -360 gives +0 where fmod gives -0: same result
    return (r < T(0) ? r + T(360) : r) - T(180);
  }
  r = std::fmod(r, T(360));  // far out, or NaN
  if (r < 0) r += T(360);
  return r - T(180);
}
inline double wrap_deg(double a) { return wrap_deg_impl(a); }
inline float wrap_deg(float a) { return wrap_deg_impl(a); }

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
