// SPDX-License-Identifier: MIT
#include "restyle/core/restyle.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "restyle/core/angles.hpp"
#include "restyle/core/train.hpp"
#include "restyle/core/warp.hpp"

namespace restyle {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Raised-cosine envelope of the offset: 1 between the first and the last
// boundary, falling to 0 over at most `fade` frames outside them, so the
// offset of a partial cycle neither steps nor switches off at a seam.
std::vector<double> envelope(const LabelledBoundaries& b, int frames, double fade) {
  std::vector<double> e(static_cast<size_t>(frames), 0.0);
  if (b.frames.size() < 2) return e;
  const int first = b.frames.front(), last = b.frames.back();
  const double lead = std::min(fade, static_cast<double>(first));
  const double tail = std::min(fade, static_cast<double>(frames - 1 - last));
  for (int t = 0; t < frames; ++t) {
    double v = 1.0;
    if (t < first) {
      const double d = first - t;
      v = lead > 0 && d < lead ? 0.5 * (1 + std::cos(kPi * d / lead)) : 0.0;
    } else if (t > last) {
      const double d = t - last;
      v = tail > 0 && d < tail ? 0.5 * (1 + std::cos(kPi * d / tail)) : 0.0;
    }
    e[static_cast<size_t>(t)] = v;
  }
  return e;
}

// The target style's mean cycle, unwrapped down the samples so that linear
// interpolation between neighbouring samples takes the short arc.
MotionMatrix target_cycle(const ActionModel& m, const StyleOffset& o) {
  MotionMatrix t = m.reference_cycle + o.gamma;
  for (Eigen::Index c = 0; c < t.cols(); ++c)
    unwrap_deg(t.data() + c, static_cast<int>(t.rows()), static_cast<int>(t.cols()));
  return t;
}

}  // namespace

Motion restyle_offline(const ActionModel& model, const Motion& clip,
                       const std::vector<StyleWeight>& styles, const ApplyOptions& options,
                       ApplyReport* report) {
  std::vector<const StyleOffset*> offsets;
  for (const StyleWeight& s : styles) {
    const StyleOffset* o = model.find_offset(s.style);
    if (!o) {
      throw std::invalid_argument(
          "action '" + model.name + "' has no style '" + s.style + "'" +
          it_has(model.offsets,
                 [](const StyleOffset& x) -> const std::string& { return x.to_style; }));
    }
    offsets.push_back(o);
  }
  const PreparedClip p = prepare_clip(model, clip, "input");
  const LabelledBoundaries& b = p.seg.boundaries;
  if (b.frames.size() < 2)
    throw std::runtime_error("no gait cycle found in the clip for action '" + model.name + "'");
  const int frames = clip.frame_count();
  const double step_frames = model.step_mean_s * clip.fps();
  std::vector<double> phase;
  std::vector<char> inside;
  phase_of_frames(b, frames, model.steps_per_cycle, model.samples_per_step, step_frames, phase,
                  inside);
  const std::vector<double> env = envelope(b, frames, options.fade_steps * step_frames);

  Motion out = clip;
  const Eigen::Index channels = clip.values.cols();
  std::vector<double> g(static_cast<size_t>(channels));
  for (size_t i = 0; i < offsets.size(); ++i) {
    const StyleOffset& o = *offsets[i];
    const double w = styles[i].weight;
    const MotionMatrix cycle = options.method == Method::kGamma ? o.gamma : target_cycle(model, o);
    for (int t = 0; t < frames; ++t) {
      const double e = env[static_cast<size_t>(t)];
      if (e == 0.0) continue;
      sample_cycle(cycle, phase[static_cast<size_t>(t)], g.data());
      for (Eigen::Index c = 0; c < channels; ++c) {
        if (!o.mask[static_cast<size_t>(c)]) continue;
        const double in = clip.values(t, c);
        const double d = options.method == Method::kGamma
                             ? g[static_cast<size_t>(c)]
                             : wrap_deg(g[static_cast<size_t>(c)] - in);
        out.values(t, c) += w * e * d;
      }
    }
  }
  if (report) {
    // What the mix added, summed over its styles (the largest of one
    // style's alone understated elderly+elderly by half).
    report->max_offset_deg =
        frames > 0 && channels > 0 ? (out.values - clip.values).cwiseAbs().maxCoeff() : 0.0;
    report->action = model.name;
    report->cycles = static_cast<int>(p.seg.cycles.size());
    report->boundaries = static_cast<int>(b.frames.size());
  }
  return out;
}

std::vector<double> action_distances(const StyleLibrary& library, const Motion& clip) {
  std::vector<double> out;
  for (const ActionModel& m : library.actions) {
    double d = std::numeric_limits<double>::infinity();
    const PreparedClip p = prepare_clip(m, clip, "input");
    if (!p.seg.cycles.empty()) {
      std::vector<MotionMatrix> cycles;
      for (const Cycle& c : p.seg.cycles)
        cycles.push_back(warp_cycle(p.unwrapped, c, m.samples_per_step));
      std::vector<char> is_angle(static_cast<size_t>(clip.channel_count()), 1);
      const MotionMatrix mean = mean_of_cycles(cycles, is_angle);
      double s = 0;
      int n = 0;
      for (Eigen::Index c = 0; c < mean.cols(); ++c) {
        if (!m.phi_channels[static_cast<size_t>(c)]) continue;
        for (Eigen::Index r = 0; r < mean.rows(); ++r) {
          const double e = wrap_deg(mean(r, c) - m.reference_cycle(r, c));
          s += e * e;
          ++n;
        }
      }
      if (n) d = std::sqrt(s / n);
    }
    out.push_back(d);
  }
  return out;
}

std::string recognise_action(const StyleLibrary& library, const std::vector<double>& d) {
  std::string best;
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < d.size(); ++i)
    if (d[i] < best_d) {
      best_d = d[i];
      best = library.actions[i].name;
    }
  return best;
}

}  // namespace restyle
