// SPDX-License-Identifier: MIT
#include "restyle/core/angles.hpp"

namespace restyle {

void unwrap_deg(double* v, int count, int stride) {
  // Same rule as numpy.unwrap(period=360): a step larger than half a turn is
  // taken the short way round; exactly half a turn keeps its sign.
  double correction = 0.0;
  double prev_raw = count > 0 ? v[0] : 0.0;
  for (int i = 1; i < count; ++i) {
    double raw = v[i * stride];
    double d = raw - prev_raw;
    double dd = wrap_deg(d);
    if (dd == -180.0 && d > 0) dd = 180.0;
    if (std::fabs(d) >= 180.0) correction += dd - d;
    prev_raw = raw;
    v[i * stride] = raw + correction;
  }
}

MotionMatrix unwrap_rotations(const Motion& m) {
  MotionMatrix out = m.values;
  const int frames = static_cast<int>(out.rows());
  const int cols = static_cast<int>(out.cols());
  for (int c : rotation_columns(m.skeleton)) unwrap_deg(out.data() + c, frames, cols);
  return out;
}

double circular_mean_deg(const double* a, int count, double fallback) {
  constexpr double kRad = 3.14159265358979323846 / 180.0;
  double s = 0, c = 0;
  for (int i = 0; i < count; ++i) {
    s += std::sin(a[i] * kRad);
    c += std::cos(a[i] * kRad);
  }
  if (s * s + c * c < 1e-18) return fallback;
  return wrap_deg(std::atan2(s, c) / kRad);
}

std::vector<int> rotation_columns(const Skeleton& s) {
  std::vector<int> out;
  for (const Joint& j : s.joints)
    for (size_t k = 0; k < j.channels.size(); ++k)
      if (is_rotation(j.channels[k])) out.push_back(j.first_channel + static_cast<int>(k));
  return out;
}

}  // namespace restyle
