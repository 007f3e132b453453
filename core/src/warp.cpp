// SPDX-License-Identifier: MIT
#include "restyle/core/warp.hpp"

#include <cmath>

#include "restyle/core/angles.hpp"

namespace restyle {

MotionMatrix warp_cycle(const MotionMatrix& a, const Cycle& cycle, int n) {
  const int steps = static_cast<int>(cycle.bounds.size()) - 1;
  MotionMatrix out(steps * n, a.cols());
  for (int k = 0; k < steps; ++k) {
    const int s = cycle.bounds[k], e = cycle.bounds[k + 1];
    const double len = e - s;
    for (int i = 0; i < n; ++i) {
      // Same sample positions as numpy.linspace(0, len, n + 1)[:-1].
      const double x = s + len * i / n;
      int f = static_cast<int>(std::floor(x));
      if (f >= e) f = e - 1;
      const double u = x - f;
      out.row(k * n + i) = (1.0 - u) * a.row(f) + u * a.row(f + 1);
    }
  }
  return out;
}

MotionMatrix mean_of_cycles(const std::vector<MotionMatrix>& cycles,
                            const std::vector<char>& is_angle) {
  const MotionMatrix& first = cycles.front();
  MotionMatrix out(first.rows(), first.cols());
  std::vector<double> buf(cycles.size());
  for (int r = 0; r < first.rows(); ++r) {
    for (int c = 0; c < first.cols(); ++c) {
      if (is_angle[c]) {
        for (size_t i = 0; i < cycles.size(); ++i) buf[i] = cycles[i](r, c);
        out(r, c) = circular_mean_deg(buf.data(), static_cast<int>(buf.size()), first(r, c));
      } else {
        double s = 0;
        for (const MotionMatrix& m : cycles) s += m(r, c);
        out(r, c) = s / static_cast<double>(cycles.size());
      }
    }
  }
  return out;
}

void phase_of_frames(const LabelledBoundaries& b, int frames, int k_steps, int n,
                     double step_frames, std::vector<double>& phase, std::vector<char>& inside) {
  phase.assign(frames, 0.0);
  inside.assign(frames, 0);
  const int total = k_steps * n;
  auto wrap_phase = [total](double p) {
    double r = std::fmod(p, static_cast<double>(total));
    return r < 0 ? r + total : r;
  };
  if (b.frames.empty()) return;
  // Phase at boundary i: its parity's step start (parity 0 for K = 1).
  auto start_of = [&](size_t i) {
    return k_steps == 1 ? 0.0 : static_cast<double>(b.parity[i] * n);
  };
  const int first = b.frames.front(), last = b.frames.back();
  const double rate = n / std::max(1.0, step_frames);  // samples per frame outside
  for (int t = 0; t < std::min(first, frames); ++t)
    phase[t] = wrap_phase(start_of(0) - rate * (first - t));
  for (size_t i = 0; i + 1 < b.frames.size(); ++i) {
    const int s = b.frames[i], e = b.frames[i + 1];
    const double p0 = start_of(i);
    for (int t = s; t < e && t < frames; ++t) {
      phase[t] = wrap_phase(p0 + n * static_cast<double>(t - s) / (e - s));
      inside[t] = 1;
    }
  }
  for (int t = last; t < frames; ++t)
    phase[t] = wrap_phase(start_of(b.frames.size() - 1) + rate * (t - last));
  if (last < frames) inside[last] = b.frames.size() > 1 ? 1 : 0;
}

void sample_cycle(const MotionMatrix& cycle, double phase, double* out) {
  const int rows = static_cast<int>(cycle.rows());
  double p = std::fmod(phase, static_cast<double>(rows));
  if (p < 0) p += rows;
  int i0 = static_cast<int>(p);
  if (i0 >= rows) i0 = rows - 1;
  const int i1 = (i0 + 1) % rows;
  const double u = p - i0;
  const double* r0 = cycle.data() + static_cast<Eigen::Index>(i0) * cycle.cols();
  const double* r1 = cycle.data() + static_cast<Eigen::Index>(i1) * cycle.cols();
  for (Eigen::Index c = 0; c < cycle.cols(); ++c) out[c] = (1.0 - u) * r0[c] + u * r1[c];
}

}  // namespace restyle
