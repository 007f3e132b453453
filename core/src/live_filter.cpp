// SPDX-License-Identifier: MIT
#include "restyle/core/live_filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "restyle/core/angles.hpp"
#include "restyle/core/segmentation.hpp"

namespace restyle {
namespace {

constexpr double kPi = 3.14159265358979323846;

double wrap_phase(double p, double total) {
  double r = std::fmod(p, total);
  return r < 0 ? r + total : r;
}
// Signed difference a - b of two phases on a cycle of `total` samples.
double phase_diff(double a, double b, double total) {
  double d = std::fmod(a - b, total);
  if (d >= total / 2) d -= total;
  if (d < -total / 2) d += total;
  return d;
}

// Row `phase` of a periodic cycle (rows x cols, row major), linear between
// neighbouring samples, added with weight `w` into `out` for masked columns.
void add_cycle(const float* cycle, int rows, int cols, double phase, float w, float* out) {
  if (!std::isfinite(phase) || !std::isfinite(w)) return;
  const double p = wrap_phase(phase, rows);
  int i0 = static_cast<int>(p);
  if (i0 >= rows) i0 = rows - 1;
  const int i1 = (i0 + 1) % rows;
  const float u = static_cast<float>(p - i0);
  const float* r0 = cycle + static_cast<size_t>(i0) * static_cast<size_t>(cols);
  const float* r1 = cycle + static_cast<size_t>(i1) * static_cast<size_t>(cols);
  for (int c = 0; c < cols; ++c) out[c] += w * ((1 - u) * r0[c] + u * r1[c]);
}

}  // namespace

const char* pass_reason_name(PassReason r) {
  switch (r) {
    case PassReason::kNone:
      return "none";
    case PassReason::kBypass:
      return "bypass";
    case PassReason::kNotConfident:
      return "not_confident";
    case PassReason::kBadValues:
      return "bad_values";
    case PassReason::kTimeBackwards:
      return "time_backwards";
    case PassReason::kNoStyle:
      return "no_style";
  }
  return "?";
}

LiveModel LiveModel::compile(const StyleLibrary& lib, const LiveOptions& options) {
  LiveModel m;
  m.options = options;
  // Options that would make the filter divide by zero fall back to defaults.
  const LiveOptions defaults;
  LiveOptions& opt = m.options;
  if (!(opt.offset_cutoff_hz > 0)) opt.offset_cutoff_hz = defaults.offset_cutoff_hz;
  if (!(opt.phi_smooth_hz > 0)) opt.phi_smooth_hz = defaults.phi_smooth_hz;
  if (!(opt.fade_s > 0)) opt.fade_s = defaults.fade_s;
  if (!(opt.fade_in_s > 0)) opt.fade_in_s = defaults.fade_in_s;
  if (!(opt.max_gap_s > 0)) opt.max_gap_s = defaults.max_gap_s;
  m.channels = lib.skeleton.channel_count();
  m.angle_channels.assign(static_cast<size_t>(m.channels), 0);
  for (int c : rotation_columns(lib.skeleton)) m.angle_channels[static_cast<size_t>(c)] = 1;
  m.inv_std.assign(static_cast<size_t>(m.channels), 1.0f);
  for (const ActionModel& a : lib.actions) {
    if (m.phi_channels.empty()) {
      // One Φ for every action (the first action's normalisation), so that
      // boundaries mean the same whichever action is being tracked.
      m.phi_channels = a.phi_channels;
      for (int c = 0; c < m.channels; ++c)
        m.inv_std[static_cast<size_t>(c)] = static_cast<float>(1.0 / a.channel_std[c]);
    }
    LiveAction la;
    la.name = a.name;
    la.steps_per_cycle = a.steps_per_cycle;
    la.samples_per_step = a.samples_per_step;
    la.step_mean_s = static_cast<float>(a.step_mean_s > 0 ? a.step_mean_s : a.step_period_s);
    la.step_period_s = static_cast<float>(a.step_period_s);
    la.reference.assign(a.reference_cycle.data(),
                        a.reference_cycle.data() + a.reference_cycle.size());
    la.boundary.assign(a.boundary_poses.data(), a.boundary_poses.data() + a.boundary_poses.size());
    la.parity_mid.assign(static_cast<size_t>(m.channels), 0.0f);
    la.parity_dir.assign(static_cast<size_t>(m.channels), 0.0f);
    if (a.steps_per_cycle == 2 && a.boundary_poses.rows() >= 2) {
      for (int c = 0; c < m.channels; ++c) {
        const double d = wrap_deg(a.boundary_poses(0, c) - a.boundary_poses(1, c));
        la.parity_dir[static_cast<size_t>(c)] = static_cast<float>(d);
        la.parity_mid[static_cast<size_t>(c)] = static_cast<float>(a.boundary_poses(1, c) + d / 2);
      }
    }
    // Mean Φ of the reference cycle in the live units (per second).
    const int rows = a.cycle_samples();
    double sum = 0;
    for (int r = 0; r < rows; ++r) {
      const int q = (r + 1) % rows;
      for (int c = 0; c < m.channels; ++c)
        if (m.phi_channels[static_cast<size_t>(c)])
          sum += std::fabs(wrap_deg(a.reference_cycle(q, c) - a.reference_cycle(r, c))) *
                 m.inv_std[static_cast<size_t>(c)];
    }
    const double cycle_s = la.step_mean_s * a.steps_per_cycle;
    la.phi_mean = static_cast<float>(cycle_s > 0 ? sum / cycle_s : 1.0);
    for (const StyleOffset& o : a.offsets) {
      la.styles.push_back(o.to_style);
      la.gamma.emplace_back(o.gamma.data(), o.gamma.data() + o.gamma.size());
    }
    m.actions.push_back(std::move(la));
  }
  if (m.phi_channels.empty()) m.phi_channels.assign(static_cast<size_t>(m.channels), 0);
  return m;
}

int LiveModel::find_action(const std::string& name) const {
  for (size_t i = 0; i < actions.size(); ++i)
    if (actions[i].name == name) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> LiveModel::style_names() const {
  std::vector<std::string> out;
  for (const LiveAction& a : actions)
    for (const std::string& s : a.styles)
      if (std::find(out.begin(), out.end(), s) == out.end()) out.push_back(s);
  return out;
}

SubjectState make_subject_state(const LiveModel& model) {
  SubjectState s;
  const size_t c = static_cast<size_t>(model.channels);
  s.style.reserve(64);
  s.prev_in.assign(c, 0.0f);
  s.unwrapped.assign(c, 0.0f);
  s.offset.assign(c, 0.0f);
  s.lp_state.assign(2 * c, 0.0f);
  s.target.assign(c, 0.0f);
  s.pose_ring.assign(4 * c, 0.0f);
  s.tracks.assign(model.actions.size(), ActionTrack{});
  s.style_of_action.assign(model.actions.size(), -1);
  s.prev_style_of_action.assign(model.actions.size(), -1);
  return s;
}

void reset_motion(SubjectState& s) noexcept {
  s.has_prev = false;
  s.action = -1;
  s.confidence = 0;
  s.still_s = 0;
  s.since_boundary_s = 1e9;
  s.last_parity = -1;
  s.boundaries = 0;
  for (ActionTrack& t : s.tracks) t = ActionTrack{};
  // The offset comes back the way it does for a new subject: crossfaded in
  // from nothing.
  std::fill(s.prev_style_of_action.begin(), s.prev_style_of_action.end(), -1);
  s.style_blend = 0;
  std::fill(s.offset.begin(), s.offset.end(), 0.0f);
  std::fill(s.lp_state.begin(), s.lp_state.end(), 0.0f);
}

bool set_style(const LiveModel& model, SubjectState& s, const std::string& style, float weight,
               float ramp_s) {
  bool known = style.empty();
  for (const LiveAction& a : model.actions)
    known = known || std::find(a.styles.begin(), a.styles.end(), style) != a.styles.end();
  if (!known || !std::isfinite(weight) || !std::isfinite(ramp_s)) return false;
  if (style != s.style) {
    // Crossfade from the current style to the new one.
    s.prev_style_of_action = s.style_of_action;
    s.style_blend = 0;
    s.style.assign(style);
    for (size_t i = 0; i < model.actions.size(); ++i) {
      const auto& st = model.actions[i].styles;
      const auto it = std::find(st.begin(), st.end(), style);
      s.style_of_action[i] = it == st.end() ? -1 : static_cast<int>(it - st.begin());
    }
  }
  s.weight_from = s.weight;
  s.target_weight = weight;
  s.ramp_s = std::max(0.0f, ramp_s);
  s.weight_ramp_t = 0;
  return true;
}

namespace {

// Squared z-distance of `pose` to row `r` of an action's reference cycle,
// on the Φ channels, with wrapped angle differences.
double pose_distance(const LiveModel& m, const LiveAction& a, const float* pose, int r) {
  const float* ref = a.reference.data() + static_cast<size_t>(r) * static_cast<size_t>(m.channels);
  double d = 0;
  for (int c = 0; c < m.channels; ++c) {
    if (!m.phi_channels[static_cast<size_t>(c)]) continue;
    const float e = wrap_deg(pose[c] - ref[c]) * m.inv_std[static_cast<size_t>(c)];
    d += static_cast<double>(e) * e;
  }
  return d;
}

// Distance of `pose` to every sample of an action's reference cycle (rms of
// wrapped differences in z units over the Φ channels); the best sample with
// a parabolic refinement. Searches all samples, or +-window around `around`.
double match_phase(const LiveModel& m, const LiveAction& a, const float* pose, double around,
                   int window, double& best_dist) {
  const int rows = a.steps_per_cycle * a.samples_per_step;
  int lo = 0, hi = rows - 1;
  if (window > 0 && window * 2 + 1 < rows) {
    lo = static_cast<int>(std::lround(around)) - window;
    hi = lo + 2 * window;
  }
  double best = 1e300, d_prev = 0, d_next = 0;
  int best_k = 0;
  double d_before = 0;  // distance at the sample before the current one
  for (int k = lo - 1; k <= hi + 1; ++k) {
    const double d = pose_distance(m, a, pose, static_cast<int>(wrap_phase(k, rows)));
    if (k >= lo && k <= hi && d < best) {
      best = d;
      best_k = k;
      d_prev = d_before;
    }
    d_before = d;
  }
  // The neighbour after the best sample, for the parabolic refinement.
  d_next = pose_distance(m, a, pose, static_cast<int>(wrap_phase(best_k + 1, rows)));
  double frac = 0;
  const double den = d_prev - 2 * best + d_next;
  if (den > 1e-12) frac = std::clamp(0.5 * (d_prev - d_next) / den, -0.5, 0.5);
  int n = 0;
  for (char c : m.phi_channels) n += c ? 1 : 0;
  best_dist = std::sqrt(best / std::max(1, n));
  return wrap_phase(best_k + frac, rows);
}

}  // namespace

FrameResult process(const LiveModel& m, SubjectState& s, std::int64_t capture_time_us,
                    const float* in, float* out) noexcept {
  FrameResult r;
  const int C = m.channels;
  for (int c = 0; c < C; ++c) {
    if (!std::isfinite(in[c])) {
      // Pass through untouched; the state is not fed the bad frame.
      if (in != out) std::memmove(out, in, sizeof(float) * static_cast<size_t>(C));
      r.reason = PassReason::kBadValues;
      return r;
    }
  }
  if (s.has_prev && capture_time_us <= s.last_time_us) {
    if (in != out) std::memmove(out, in, sizeof(float) * static_cast<size_t>(C));
    r.reason = PassReason::kTimeBackwards;
    return r;
  }
  const LiveOptions& o = m.options;
  double dt = s.has_prev ? (capture_time_us - s.last_time_us) * 1e-6 : 0.0;
  if (dt > o.max_gap_s) {
    reset_motion(s);
    dt = 0;
  }
  ++s.frames;
  s.last_time_us = capture_time_us;

  // Online unwrap and the net velocity Φ (eq. 4-7, magnitudes, per second).
  double phi_raw = 0;
  for (int c = 0; c < C; ++c) {
    const size_t i = static_cast<size_t>(c);
    if (!m.angle_channels[i]) {
      s.unwrapped[i] = in[c];
      continue;
    }
    if (!s.has_prev) {
      s.unwrapped[i] = in[c];
      continue;
    }
    const float d = wrap_deg(in[c] - s.prev_in[i]);
    s.unwrapped[i] += d;
    if (m.phi_channels[i]) phi_raw += std::fabs(d) * m.inv_std[i];
  }
  std::memcpy(s.prev_in.data(), in, sizeof(float) * static_cast<size_t>(C));
  std::memmove(s.pose_ring.data() + C, s.pose_ring.data(),
               sizeof(float) * 3 * static_cast<size_t>(C));
  std::memcpy(s.pose_ring.data(), s.unwrapped.data(), sizeof(float) * static_cast<size_t>(C));

  double phi_s = 0;
  if (dt > 0) {
    phi_raw /= dt;
    const Biquad f = butter2_lowpass(o.phi_smooth_hz, 1.0 / dt);
    const double* b = f.b;
    const double* a = f.a;
    phi_s = b[0] * phi_raw + b[1] * s.phi_x[0] + b[2] * s.phi_x[1] - a[1] * s.phi_y[0] -
            a[2] * s.phi_y[1];
    s.phi_x[1] = s.phi_x[0];
    s.phi_x[0] = static_cast<float>(phi_raw);
    s.phi_y[1] = s.phi_y[0];
    s.phi_y[0] = static_cast<float>(phi_s);
  }
  const bool first = !s.has_prev;
  s.has_prev = true;

  // Phase of every action from the pose: the nearest sample of its base
  // reference cycle, tracked by an alpha-beta filter so that the phase
  // advances smoothly and at the performer's own rate.
  int best_action = -1;
  double best_match = 1e300;
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    const LiveAction& a = m.actions[ai];
    ActionTrack& t = s.tracks[ai];
    const int rows = a.steps_per_cycle * a.samples_per_step;
    const double nominal_rate = a.samples_per_step / std::max(1e-3f, a.step_mean_s);
    if (t.rate <= 0) t.rate = nominal_rate;
    const double predicted = wrap_phase(t.phase + t.rate * dt, rows);
    double dist = 0;
    const double measured = match_phase(m, a, s.unwrapped.data(), predicted,
                                        t.locked ? a.samples_per_step / 3 : 0, dist);
    if (!t.locked || first) {
      t.phase = measured;
      t.locked = true;
      t.match = dist;
    } else {
      const double e = phase_diff(measured, predicted, rows);
      // Gains of a critically damped tracker with a time constant of about
      // a quarter step: the phase follows the pose without its jitter.
      const double alpha = 0.35, beta = 0.04;
      t.phase = wrap_phase(predicted + alpha * e, rows);
      if (dt > 0)
        t.rate = std::clamp(t.rate + beta * e / dt, 0.5 * nominal_rate, 2.0 * nominal_rate);
      t.match += 0.2 * (dist - t.match);
    }
    if (t.match < best_match) {
      best_match = t.match;
      best_action = static_cast<int>(ai);
    }
  }

  // Boundaries: minima of the smoothed Φ, confirmed one frame late and
  // known to lag by the smoothing filter's group delay; at a confirmed
  // boundary the phase of the current action is pulled towards the step
  // start its parity says.
  s.since_boundary_s += dt;
  if (dt > 0 && s.frames > 3 && s.action >= 0) {
    const LiveAction& a = m.actions[static_cast<size_t>(s.action)];
    ActionTrack& t = s.tracks[static_cast<size_t>(s.action)];
    const bool minimum = s.phi_hist[0] <= s.phi_hist[1] && s.phi_hist[0] < phi_s;
    const double delay = dt + std::sqrt(2.0) / (2 * kPi * o.phi_smooth_hz);
    if (minimum && s.since_boundary_s - delay > 0.6 * a.step_period_s) {
      int parity = 0;
      if (a.steps_per_cycle == 2) {
        // The pose nearest the boundary in time: ~delay/dt frames back.
        const int back = std::clamp(static_cast<int>(std::lround(delay / dt)), 0, 3);
        const float* pose = s.pose_ring.data() + static_cast<size_t>(back) * static_cast<size_t>(C);
        double score = 0;
        for (int c = 0; c < C; ++c)
          if (m.phi_channels[static_cast<size_t>(c)])
            score += wrap_deg(pose[c] - a.parity_mid[static_cast<size_t>(c)]) *
                     a.parity_dir[static_cast<size_t>(c)];
        parity = score > 0 ? 0 : 1;
      }
      const int rows = a.steps_per_cycle * a.samples_per_step;
      const double at_boundary = t.phase - t.rate * delay;
      const double e = phase_diff(parity * a.samples_per_step, at_boundary, rows);
      // Only small corrections are trusted: a large one means a spurious
      // minimum (extra shallow minima inside elderly steps). Trusting large
      // ones during the first boundaries was measured and made runs worse.
      if (std::fabs(e) < 0.35 * a.samples_per_step) t.pending += 0.5 * e;
      ++s.boundaries;
      s.since_boundary_s = delay;
      s.last_parity = parity;
    }
  }
  s.phi_hist[1] = s.phi_hist[0];
  s.phi_hist[0] = static_cast<float>(phi_s);
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    ActionTrack& t = s.tracks[ai];
    const LiveAction& a = m.actions[ai];
    const int rows = a.steps_per_cycle * a.samples_per_step;
    const double take = t.pending * 0.3;  // spread the correction over a few frames
    t.phase = wrap_phase(t.phase + take, rows);
    t.pending -= take;
  }

  // Action recognition with hysteresis: switch only when another action
  // matches clearly better.
  if (s.action < 0 || (best_action >= 0 && best_action != s.action &&
                       best_match < 0.8 * s.tracks[static_cast<size_t>(s.action)].match))
    s.action = best_action;

  // Confidence: the pose is near a reference cycle and the body moves.
  bool cycling = s.action >= 0 && best_match < o.match_limit;
  if (s.action >= 0) {
    const LiveAction& a = m.actions[static_cast<size_t>(s.action)];
    if (dt > 0 && phi_s < o.still_fraction * a.phi_mean)
      s.still_s += dt;
    else if (dt > 0)
      s.still_s = 0;
    if (s.still_s > o.still_after_s) cycling = false;
  }
  const double fade_rate = dt / std::max(1e-3f, o.fade_s);
  const float conf_target = cycling ? 1.0f : 0.0f;
  if (conf_target > s.confidence)
    s.confidence =
        std::min(1.0f, s.confidence + static_cast<float>(dt / std::max(1e-3f, o.fade_in_s)));
  else
    s.confidence = std::max(0.0f, s.confidence - static_cast<float>(fade_rate));
  // The very first frame of a subject starts a third of the way in, so short
  // clips are styled from their first step; after a reset (a gap) the
  // offset fades in from zero like every other change.
  if (first && cycling && s.frames == 1) s.confidence = 1.0f / 3;

  // Ramps of the user weight and the style crossfade.
  if (s.weight_ramp_t < 1) {
    s.weight_ramp_t =
        s.ramp_s > 0 ? std::min(1.0f, s.weight_ramp_t + static_cast<float>(dt / s.ramp_s)) : 1.0f;
    const float u = 0.5f - 0.5f * std::cos(static_cast<float>(kPi) * s.weight_ramp_t);
    s.weight = s.weight_from + (s.target_weight - s.weight_from) * u;
  } else {
    s.weight = s.target_weight;
  }
  // A style change crossfades over the requested ramp (over the fade time
  // when no ramp was asked for: a change is never a step); bypass fades too.
  const double style_rate = s.ramp_s > 0 ? dt / s.ramp_s : fade_rate;
  s.style_blend = std::min(1.0f, s.style_blend + static_cast<float>(style_rate));
  const float bypass_goal = s.bypass ? 0.0f : 1.0f;
  s.bypass_gain += std::clamp(bypass_goal - s.bypass_gain, static_cast<float>(-fade_rate),
                              static_cast<float>(fade_rate));
  const float bypass_gain = s.bypass_gain;
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    ActionTrack& t = s.tracks[ai];
    const float goal = static_cast<int>(ai) == s.action ? 1.0f : 0.0f;
    t.blend +=
        std::clamp(goal - t.blend, static_cast<float>(-fade_rate), static_cast<float>(fade_rate));
    if (first) t.blend = goal;
  }

  // Γ at the tracked phase, led by the offset low-pass's group delay so the
  // filtered offset is not late; weighted by action blend, style crossfade,
  // confidence and the user's weight (eq. 13).
  std::fill(s.target.begin(), s.target.end(), 0.0f);
  const double lp_delay = std::sqrt(2.0) / (2 * kPi * o.offset_cutoff_hz);
  float applied = 0;
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    const ActionTrack& t = s.tracks[ai];
    if (t.blend <= 0) continue;
    const LiveAction& a = m.actions[ai];
    const int rows = a.steps_per_cycle * a.samples_per_step;
    const double ph = t.phase + t.rate * lp_delay;
    const float g = t.blend * s.confidence * s.weight * bypass_gain;
    const int now = s.style_of_action[ai], before = s.prev_style_of_action[ai];
    if (now >= 0)
      add_cycle(a.gamma[static_cast<size_t>(now)].data(), rows, C, ph, g * s.style_blend,
                s.target.data());
    if (before >= 0 && s.style_blend < 1)
      add_cycle(a.gamma[static_cast<size_t>(before)].data(), rows, C, ph, g * (1 - s.style_blend),
                s.target.data());
    if (static_cast<int>(ai) == s.action) {
      applied = g;
      r.phase = static_cast<float>(t.phase / rows);
    }
  }
  // Causal low-pass on the offset, not on the motion.
  if (dt > 0) {
    const Biquad f = butter2_lowpass(o.offset_cutoff_hz, 1.0 / dt);
    const double* b = f.b;
    const double* a = f.a;
    for (int c = 0; c < C; ++c) {
      float* z = s.lp_state.data() + 2 * static_cast<size_t>(c);
      const double x = s.target[static_cast<size_t>(c)];
      const double y = b[0] * x + z[0];
      z[0] = static_cast<float>(b[1] * x - a[1] * y + z[1]);
      z[1] = static_cast<float>(b[2] * x - a[2] * y);
      s.offset[static_cast<size_t>(c)] = static_cast<float>(y);
    }
  } else {
    // First frame: start the filter at rest on the current target.
    for (int c = 0; c < C; ++c) {
      const float x = s.target[static_cast<size_t>(c)];
      s.offset[static_cast<size_t>(c)] = x;
      float* z = s.lp_state.data() + 2 * static_cast<size_t>(c);
      const Biquad f = butter2_lowpass(o.offset_cutoff_hz, 30.0);
      const double* b = f.b;
      const double* a = f.a;
      // Steady state of the transposed direct form for a constant input x.
      z[1] = static_cast<float>((b[2] - a[2]) * x);
      z[0] = static_cast<float>((b[1] - a[1]) * x + z[1]);
    }
  }
  // Once nothing is asked for, the low-pass tail is cut below a thousandth
  // of a degree, so the output is the input again and says so.
  float target_peak = 0, offset_peak = 0;
  for (int c = 0; c < C; ++c) {
    target_peak = std::max(target_peak, std::fabs(s.target[static_cast<size_t>(c)]));
    offset_peak = std::max(offset_peak, std::fabs(s.offset[static_cast<size_t>(c)]));
  }
  if (target_peak == 0 && offset_peak < 1e-3f) {
    std::fill(s.offset.begin(), s.offset.end(), 0.0f);
    std::fill(s.lp_state.begin(), s.lp_state.end(), 0.0f);
  }
  bool finite = true;
  float peak = 0;
  for (int c = 0; c < C; ++c) {
    const float v = s.offset[static_cast<size_t>(c)];
    finite = finite && std::isfinite(v);
    peak = std::max(peak, std::fabs(v));
  }
  if (!finite) {
    // Never publish NaN: drop the offset state and pass the frame through.
    std::fill(s.offset.begin(), s.offset.end(), 0.0f);
    std::fill(s.lp_state.begin(), s.lp_state.end(), 0.0f);
    peak = 0;
  }
  for (int c = 0; c < C; ++c) out[c] = in[c] + s.offset[static_cast<size_t>(c)];
  r.action = s.action;
  r.weight = applied;
  if (peak > 0) {
    r.status = FrameStatus::kRestyled;
    r.reason = PassReason::kNone;
  } else {
    r.status = FrameStatus::kPassThrough;
    r.reason = s.bypass ? PassReason::kBypass
               : s.action >= 0 && s.style_of_action[static_cast<size_t>(s.action)] < 0
                   ? PassReason::kNoStyle
                   : PassReason::kNotConfident;
  }
  return r;
}

}  // namespace restyle
