// SPDX-License-Identifier: MIT
#include "restyle/core/score.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "restyle/core/angles.hpp"
#include "restyle/core/kinematics.hpp"

namespace restyle {
namespace {

// numpy.interp at one point: sample positions `xp` ascending, values
// fp[i * stride]. The branches follow numpy's compiled loop (an exact hit
// returns the sample itself; outside the range the end values are held) so
// that results agree to the last bit.
double np_interp(const std::vector<double>& xp, const double* fp, Eigen::Index stride, double x) {
  const size_t n = xp.size();
  const auto it = std::upper_bound(xp.begin(), xp.end(), x);
  if (it == xp.begin()) return fp[0];
  const size_t j = static_cast<size_t>(it - xp.begin()) - 1;
  const auto at = [&](size_t i) { return fp[static_cast<Eigen::Index>(i) * stride]; };
  if (j >= n - 1) return at(n - 1);
  if (xp[j] == x) return at(j);
  const double slope = (at(j + 1) - at(j)) / (xp[j + 1] - xp[j]);
  return slope * (x - xp[j]) + at(j);
}

std::vector<std::string> rotation_names(const Skeleton& s) {
  std::vector<std::string> all = s.channel_names();
  std::vector<std::string> out;
  for (int c : rotation_columns(s)) out.push_back(all[static_cast<size_t>(c)]);
  return out;
}

std::vector<char> rotation_mask(const Skeleton& s) {
  std::vector<char> m(static_cast<size_t>(s.channel_count()), 0);
  for (int c : rotation_columns(s)) m[static_cast<size_t>(c)] = 1;
  return m;
}

// The root joint's translation channels, in frame order.
std::vector<int> root_position_columns(const Skeleton& s) {
  std::vector<int> out;
  if (s.joints.empty()) return out;
  const Joint& root = s.joints.front();
  for (size_t k = 0; k < root.channels.size(); ++k)
    if (!is_rotation(root.channels[k])) out.push_back(root.first_channel + static_cast<int>(k));
  return out;
}

// The scorer's rotations: numpy.degrees(numpy.unwrap(numpy.radians(x)))
// along time, operation for operation. Not unwrap_deg: the trip through
// radians moves values by an ulp or two, which is enough to turn which of two
// frames is a minimum of Φ where a clip has two equal neighbours (a perfectly
// periodic synthetic walk has), and so which frames bound a cycle.
MotionMatrix scorer_rotations(const Motion& m) {
  MotionMatrix out = m.values;
  const Eigen::Index n = out.rows();
  constexpr double kPiD = 3.141592653589793;
  constexpr double kDegToRad = kPiD / 180.0, kRadToDeg = 180.0 / kPiD;  // numpy's deg2rad, rad2deg
  const double period = 2 * kPiD, high = period / 2, low = -high;
  std::vector<double> p(static_cast<size_t>(n));
  for (int c : rotation_columns(m.skeleton)) {
    for (Eigen::Index t = 0; t < n; ++t) p[static_cast<size_t>(t)] = out(t, c) * kDegToRad;
    double sum = 0;  // cumsum of the corrections
    for (Eigen::Index t = 1; t < n; ++t) {
      const double dd = p[static_cast<size_t>(t)] - p[static_cast<size_t>(t - 1)];
      // numpy.mod: fmod, moved to the divisor's sign.
      double mod = std::fmod(dd - low, period);
      if (mod != 0) {
        if ((period < 0) != (mod < 0)) mod += period;
      } else {
        mod = std::copysign(0.0, period);
      }
      double ddmod = mod + low;
      if (ddmod == low && dd > 0) ddmod = high;
      const double correct = std::fabs(dd) < high ? 0.0 : ddmod - dd;
      sum += correct;
      out(t, c) = (p[static_cast<size_t>(t)] + sum) * kRadToDeg;
    }
    if (n > 0) out(0, c) = p[0] * kRadToDeg;
  }
  return out;
}

std::string lower(std::string s) {
  for (char& ch : s) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return s;
}

}  // namespace

ScoreReference make_score_reference(const Motion& base_ref) {
  ScoreReference r;
  r.channels = default_phi_channels(base_ref.skeleton);
  const MotionMatrix a = scorer_rotations(base_ref);
  const double fps = base_ref.fps();
  const Eigen::VectorXd phi = net_velocity(a, fps, r.channels, channel_stats(a));
  // The reference's step in seconds, so that clips at other rates are cut
  // with the same rhythm; the reference itself is then cut with it too,
  // rounding exactly as the scorer's period_s * fps does.
  r.step_period_s = step_period_frames(phi, fps) * base_ref.frame_time_s;
  const double period_frames =
      r.step_period_s > 0 ? r.step_period_s * fps : step_period_frames(phi, fps);
  const std::vector<int> b = find_minima(phi, 0.6 * period_frames);
  r.parity = make_parity_reference(a, b, r.channels);
  return r;
}

std::vector<Cycle> score_cycles(const ScoreReference& ref, const Motion& clip,
                                const MotionMatrix& unwrapped) {
  return segment(unwrapped, clip.fps(), ref.channels, &ref.parity, ref.step_period_s, 2).cycles;
}

MotionMatrix mean_cycle(const Skeleton& s, const MotionMatrix& a, const std::vector<Cycle>& cycles,
                        int samples_per_step) {
  if (cycles.empty()) throw std::runtime_error("no complete gait cycle found");
  const size_t steps = cycles.front().bounds.size() - 1;
  const int n = samples_per_step;
  const Eigen::Index rows = static_cast<Eigen::Index>(steps) * n;
  const Eigen::Index cols = a.cols();
  const std::vector<char> rot = rotation_mask(s);
  // Paper's piecewise time warp: every step is stretched linearly onto n
  // canonical samples, boundaries landing on multiples of n.
  auto warp = [&](const Cycle& cyc) {
    MotionMatrix w(rows, cols);
    for (size_t k = 0; k < steps; ++k) {
      const int first = cyc.bounds[k];
      const int len = cyc.bounds[k + 1] - first + 1;
      std::vector<double> xp(static_cast<size_t>(len));
      for (int i = 0; i < len; ++i) xp[static_cast<size_t>(i)] = i;
      // numpy.linspace(0, len - 1, n + 1): x_i = i * step; the last sample
      // (the end frame, which starts the next step) is dropped.
      const double step = (len - 1) / static_cast<double>(n);
      for (int i = 0; i < n; ++i) {
        const double x = i * step;
        for (Eigen::Index c = 0; c < cols; ++c)
          w(static_cast<Eigen::Index>(k) * n + i, c) = np_interp(xp, &a(first, c), cols, x);
      }
    }
    return w;
  };
  const MotionMatrix w0 = warp(cycles.front());
  MotionMatrix sum = MotionMatrix::Zero(rows, cols);
  for (size_t i = 0; i < cycles.size(); ++i) {
    if (cycles[i].bounds.size() != steps + 1) throw std::invalid_argument("cycles of mixed length");
    const MotionMatrix w = i == 0 ? w0 : warp(cycles[i]);
    for (Eigen::Index r = 0; r < rows; ++r)
      for (Eigen::Index c = 0; c < cols; ++c)
        sum(r, c) += rot[static_cast<size_t>(c)] ? wrap_deg(w(r, c) - w0(r, c)) : w(r, c);
  }
  // Circular mean about the first cycle: W0 + mean(wrap(W - W0)), which stays
  // on W0's branch and is exact for spreads under half a turn.
  const double count = static_cast<double>(cycles.size());
  MotionMatrix m(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (Eigen::Index c = 0; c < cols; ++c)
      m(r, c) = rot[static_cast<size_t>(c)] ? w0(r, c) + sum(r, c) / count : sum(r, c) / count;
  return m;
}

double cycle_distance(const MotionMatrix& a, const MotionMatrix& b,
                      const std::vector<char>& channels) {
  double sq = 0;
  long count = 0;
  for (Eigen::Index r = 0; r < a.rows(); ++r)
    for (Eigen::Index c = 0; c < a.cols(); ++c) {
      if (!channels[static_cast<size_t>(c)]) continue;
      const double d = wrap_deg(a(r, c) - b(r, c));
      sq += d * d;
      ++count;
    }
  return std::sqrt(sq / static_cast<double>(count));
}

MotionMatrix at_rate(const MotionMatrix& v, double src_ft, double dst_ft) {
  if (std::fabs(src_ft - dst_ft) < 1e-6 || v.rows() == 0) return v;
  const Eigen::Index n = v.rows();
  std::vector<double> t_src(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i)
    t_src[static_cast<size_t>(i)] = static_cast<double>(i) * src_ft;
  // numpy.arange(0, t_last + 1e-9, dst): ceil(stop / step) points i * step.
  const double stop = t_src.back() + 1e-9;
  const Eigen::Index m =
      std::max<Eigen::Index>(0, static_cast<Eigen::Index>(std::ceil(stop / dst_ft)));
  MotionMatrix out(m, v.cols());
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index c = 0; c < v.cols(); ++c)
      out(i, c) = np_interp(t_src, &v(0, c), v.cols(), static_cast<double>(i) * dst_ft);
  return out;
}

double jerk_rms(const MotionMatrix& v, double ft, const std::vector<char>& channels) {
  const Eigen::Index n = v.rows();
  double sq = 0;
  long count = 0;
  for (Eigen::Index c = 0; c < v.cols(); ++c) {
    if (!channels[static_cast<size_t>(c)]) continue;
    // Third difference as numpy.diff(x, 3) forms it: three first differences
    // in turn (a different grouping would round differently).
    for (Eigen::Index t = 0; t + 3 < n; ++t) {
      const double d1a = v(t + 1, c) - v(t, c);
      const double d1b = v(t + 2, c) - v(t + 1, c);
      const double d1c = v(t + 3, c) - v(t + 2, c);
      const double d3 = (d1c - d1b) - (d1b - d1a);
      sq += d3 * d3;
      ++count;
    }
  }
  if (count == 0) return std::numeric_limits<double>::quiet_NaN();
  return std::sqrt(sq / static_cast<double>(count)) / std::pow(ft, 3.0);
}

std::optional<double> foot_skate(const Motion& clip) {
  const Skeleton& s = clip.skeleton;
  std::vector<size_t> feet;
  for (const char* key : {"toe", "foot"}) {
    for (size_t j = 0; j < s.joints.size(); ++j)
      if (lower(s.joints[j].name).find(key) != std::string::npos) feet.push_back(j);
    if (!feet.empty()) break;
  }
  const Eigen::Index n = clip.values.rows();
  if (feet.empty() || n == 0) return std::nullopt;
  // Up axis 1 and horizontal axes 0 and 2, as the scorer fixes them.
  std::vector<std::vector<Eigen::Vector3d>> p(feet.size(),
                                              std::vector<Eigen::Vector3d>(static_cast<size_t>(n)));
  for (Eigen::Index t = 0; t < n; ++t) {
    const Pose pose = forward_kinematics(s, clip.values.row(t).data());
    for (size_t f = 0; f < feet.size(); ++f) p[f][static_cast<size_t>(t)] = pose.position[feet[f]];
  }
  double sum = 0;
  int used = 0;
  for (const auto& q : p) {
    double h_min = q[0][1], h_max = q[0][1];
    for (const auto& x : q) {
      h_min = std::min(h_min, x[1]);
      h_max = std::max(h_max, x[1]);
    }
    const double low = h_min + 0.2 * (h_max - h_min);
    double speed = 0;
    int contacts = 0;
    for (size_t t = 0; t + 1 < q.size(); ++t) {
      if (!(q[t + 1][1] < low && q[t][1] < low)) continue;
      const double dx = q[t + 1][0] - q[t][0];
      const double dz = q[t + 1][2] - q[t][2];
      speed += std::sqrt(dx * dx + dz * dz) / clip.frame_time_s;
      ++contacts;
    }
    if (contacts > 0) {
      sum += speed / contacts;
      ++used;
    }
  }
  if (used == 0) return std::nullopt;
  return sum / used;
}

StyleScore score_restyle(const Motion& base_ref, const Motion& input, const Motion& output,
                         const Motion& truth, const Motion* truth_other) {
  const std::vector<std::string> names = rotation_names(base_ref.skeleton);
  const std::pair<const char*, const Motion*> roles[] = {
      {"input", &input}, {"output", &output}, {"truth", &truth}, {"truth_other", truth_other}};
  // The scorer checks input, output and truth; truth_other is checked too,
  // since a different layout there would silently compare wrong channels.
  for (const auto& [role, m] : roles)
    if (m && rotation_names(m->skeleton) != names)
      throw std::runtime_error(std::string(role) + ": skeleton channels differ from base_ref");

  const ScoreReference ref = make_score_reference(base_ref);
  const std::vector<char>& mask = ref.channels;
  const MotionMatrix ui = scorer_rotations(input);
  const MotionMatrix uo = scorer_rotations(output);
  const MotionMatrix ut = scorer_rotations(truth);
  auto mean_of = [&](const char* role, const Motion& m, const MotionMatrix& u, int& count) {
    const std::vector<Cycle> cyc = score_cycles(ref, m, u);
    if (cyc.empty()) throw std::runtime_error(std::string(role) + ": no complete gait cycle found");
    count = static_cast<int>(cyc.size());
    return mean_cycle(m.skeleton, u, cyc);
  };

  StyleScore r;
  const MotionMatrix mi = mean_of("input", input, ui, r.cycles_input);
  const MotionMatrix mo = mean_of("output", output, uo, r.cycles_output);
  const MotionMatrix mt = mean_of("truth", truth, ut, r.cycles_truth);
  r.input_dist = cycle_distance(mi, mt, mask);
  r.output_dist = cycle_distance(mo, mt, mask);
  if (truth_other) {
    int unused = 0;
    const MotionMatrix mx =
        mean_of("truth_other", *truth_other, scorer_rotations(*truth_other), unused);
    r.has_floor = true;
    r.floor_dist = cycle_distance(mx, mt, mask);
    const double den = r.input_dist - r.floor_dist;
    r.gap_defined = den > 1e-9;
    if (r.gap_defined) r.gap_closed = (r.input_dist - r.output_dist) / den;
  }

  // Jerk of all three at the output's frame time, so that a change of rate
  // does not pass for a change of smoothness.
  const double ft = output.frame_time_s;
  r.jerk_input = jerk_rms(at_rate(ui, input.frame_time_s, ft), ft, mask);
  r.jerk_truth = jerk_rms(at_rate(ut, truth.frame_time_s, ft), ft, mask);
  r.jerk_output = jerk_rms(uo, ft, mask);
  r.jerk_ratio = r.jerk_output / std::max(r.jerk_input, r.jerk_truth);

  const std::optional<double> si = foot_skate(input);
  const std::optional<double> so = foot_skate(output);
  if (si && *si != 0.0 && so) {
    r.has_foot_skate = true;
    r.foot_skate_input = *si;
    r.foot_skate_output = *so;
    r.foot_skate_ratio = *so / *si;
  }

  r.frames_input = input.frame_count();
  r.frames_output = output.frame_count();
  r.frame_time_input_s = input.frame_time_s;
  r.frame_time_output_s = ft;
  const std::vector<int> pos_in = root_position_columns(input.skeleton);
  const std::vector<int> pos_out = root_position_columns(output.skeleton);
  if (std::fabs(input.frame_time_s - ft) < 1e-6 && input.frame_count() == output.frame_count() &&
      input.frame_count() > 0 && !pos_in.empty() && pos_in.size() == pos_out.size()) {
    r.has_root_translation_change = true;
    for (Eigen::Index t = 0; t < input.values.rows(); ++t)
      for (size_t k = 0; k < pos_in.size(); ++k)
        r.root_translation_change =
            std::max(r.root_translation_change,
                     std::fabs(output.values(t, pos_out[k]) - input.values(t, pos_in[k])));
  }
  return r;
}

}  // namespace restyle
