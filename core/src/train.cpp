// SPDX-License-Identifier: MIT
#include "restyle/core/train.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>

#include "restyle/core/angles.hpp"
#include "restyle/core/warp.hpp"

namespace restyle {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::vector<char> angle_columns(const Skeleton& s) {
  std::vector<char> out(static_cast<size_t>(s.channel_count()), 0);
  for (int c : rotation_columns(s)) out[static_cast<size_t>(c)] = 1;
  return out;
}

// The joints that carry the global position and heading: the root and the
// first joint below it. Style is never applied there (DESIGN.md §Heading).
bool carries_heading(const Skeleton& s, size_t j) {
  if (j == 0) return true;
  return j == 1 && s.joints[1].parent == 0;
}

ParityReference parity_from_poses(const ActionModel& m) {
  ParityReference ref;
  ref.channels = m.phi_channels;
  const Eigen::Index c = m.boundary_poses.cols();
  ref.mid = Eigen::VectorXd::Zero(c);
  ref.dir = Eigen::VectorXd::Zero(c);
  if (m.steps_per_cycle != 2 || m.boundary_poses.rows() < 2) return ref;
  for (Eigen::Index i = 0; i < c; ++i) {
    const double m0 = m.boundary_poses(0, i), m1 = m.boundary_poses(1, i);
    ref.dir[i] = wrap_deg(m0 - m1);
    ref.mid[i] = m1 + ref.dir[i] / 2;
  }
  return ref;
}

std::vector<MotionMatrix> warped_cycles(const PreparedClip& p, int n) {
  std::vector<MotionMatrix> out;
  for (const Cycle& c : p.seg.cycles) out.push_back(warp_cycle(p.unwrapped, c, n));
  return out;
}

void step_stats(const std::vector<PreparedClip>& clips, double& mean_s, double& std_s) {
  std::vector<double> d;
  for (const PreparedClip& p : clips) {
    const auto& f = p.seg.boundaries.frames;
    for (size_t i = 0; i + 1 < f.size(); ++i) d.push_back((f[i + 1] - f[i]) / p.fps);
  }
  mean_s = std_s = 0;
  if (d.empty()) return;
  for (double x : d) mean_s += x;
  mean_s /= static_cast<double>(d.size());
  for (double x : d) std_s += (x - mean_s) * (x - mean_s);
  std_s = std::sqrt(std_s / static_cast<double>(d.size()));
}

}  // namespace

std::vector<char> default_mask(const Skeleton& s, bool with_head) {
  static const char* kWords[] = {"spine",  "chest", "neck",  "torso",    "shoulder",
                                 "arm",    "hand",  "elbow", "wrist",    "clavicle",
                                 "collar", "leg",   "thigh", "knee",     "shin",
                                 "foot",   "ankle", "toe",   "hipjoint", "head"};
  std::vector<char> out(static_cast<size_t>(s.channel_count()), 0);
  for (size_t j = 0; j < s.joints.size(); ++j) {
    if (carries_heading(s, j)) continue;
    const std::string name = lower(s.joints[j].name);
    if (!with_head && name.find("head") != std::string::npos) continue;
    bool hit = false;
    for (const char* w : kWords) hit = hit || name.find(w) != std::string::npos;
    if (!hit) continue;
    const Joint& joint = s.joints[j];
    for (size_t k = 0; k < joint.channels.size(); ++k)
      if (is_rotation(joint.channels[k])) out[static_cast<size_t>(joint.first_channel) + k] = 1;
  }
  return out;
}

std::vector<char> mask_from_joints(const Skeleton& s, const std::vector<std::string>& joints) {
  std::vector<char> out(static_cast<size_t>(s.channel_count()), 0);
  for (const std::string& name : joints) {
    const int j = s.find_joint(name);
    if (j < 0)
      throw std::invalid_argument("mask names joint '" + name + "', which the skeleton lacks");
    if (carries_heading(s, static_cast<size_t>(j)))
      throw std::invalid_argument("mask names joint '" + name +
                                  "', which carries the global position and heading; it is "
                                  "never offset");
    const Joint& joint = s.joints[static_cast<size_t>(j)];
    for (size_t k = 0; k < joint.channels.size(); ++k)
      if (is_rotation(joint.channels[k])) out[static_cast<size_t>(joint.first_channel) + k] = 1;
  }
  return out;
}

PreparedClip prepare_clip(const ActionModel& model, const Motion& clip, const std::string& name,
                          const PhiOptions& phi) {
  PreparedClip p;
  p.name = name;
  p.fps = clip.fps();
  p.unwrapped = unwrap_rotations(clip);
  const ParityReference ref = parity_from_poses(model);
  p.seg =
      segment(p.unwrapped, p.fps, model.phi_channels, model.steps_per_cycle == 2 ? &ref : nullptr,
              model.step_period_s, model.steps_per_cycle, phi);
  return p;
}

namespace {
// "base clip walk_002.bvh", or "base clip 2" when the clip has no name.
std::string clip_name(const char* side, std::size_t i, const std::vector<std::string>& names) {
  return std::string(side) + " clip " + (i < names.size() ? names[i] : std::to_string(i + 1));
}
}  // namespace

ActionModel build_action_model(const std::string& action, const std::string& base_style,
                               const std::vector<const Motion*>& base, const TrainOptions& o) {
  if (base.empty()) throw std::invalid_argument("no base clip given");
  const Motion& first = *base.front();
  ActionModel m;
  m.name = action;
  m.base_style = base_style;
  m.steps_per_cycle = o.steps_per_cycle;
  m.samples_per_step = o.samples_per_step;
  m.phi_channels = default_phi_channels(first.skeleton);

  // Step period and parity come from the first base clip, the way the
  // scorer takes them from its base reference: the minima spacing is the
  // base style's own, and left/right is told by its boundary poses.
  const MotionMatrix u0 = unwrap_rotations(first);
  const ChannelStats st0 = channel_stats(u0);
  const Eigen::VectorXd phi0 = net_velocity(u0, first.fps(), m.phi_channels, st0, o.phi);
  const int period = step_period_frames(phi0, first.fps());
  m.step_period_s = period / first.fps();
  const std::vector<int> minima = find_minima(phi0, 0.6 * period);
  const int channels = first.channel_count();
  m.boundary_poses = MotionMatrix::Zero(m.steps_per_cycle, channels);
  if (m.steps_per_cycle == 2) {
    if (minima.size() < 4)
      throw std::runtime_error(clip_name("base", 0, o.base_names) + " has " +
                               std::to_string(minima.size()) +
                               " steps; a reference needs at least 4");
    const ParityReference ref = make_parity_reference(u0, minima, m.phi_channels);
    for (int c = 0; c < channels; ++c) {
      m.boundary_poses(0, c) = wrap_deg(ref.mid[c] + ref.dir[c] / 2);
      m.boundary_poses(1, c) = wrap_deg(ref.mid[c] - ref.dir[c] / 2);
    }
  }

  std::vector<PreparedClip> clips;
  std::vector<MotionMatrix> cycles;
  for (size_t i = 0; i < base.size(); ++i) {
    const std::string name = clip_name("base", i, o.base_names);
    clips.push_back(prepare_clip(m, *base[i], name, o.phi));
    if (clips.back().seg.cycles.empty())
      throw std::runtime_error(name + " holds no complete cycle");
    for (MotionMatrix& w : warped_cycles(clips.back(), m.samples_per_step))
      cycles.push_back(std::move(w));
  }
  if (m.steps_per_cycle == 1) {
    // Without parity the single boundary pose is the mean start of a cycle.
    for (int c = 0; c < channels; ++c) {
      std::vector<double> v;
      for (const MotionMatrix& w : cycles) v.push_back(w(0, c));
      m.boundary_poses(0, c) = circular_mean_deg(v.data(), static_cast<int>(v.size()));
    }
  }
  m.reference_cycle = mean_of_cycles(cycles, angle_columns(first.skeleton));

  // Normalisation statistics over every base frame, for the live Φ.
  Eigen::Index rows = 0;
  for (const PreparedClip& p : clips) rows += p.unwrapped.rows();
  MotionMatrix all(rows, channels);
  Eigen::Index r = 0;
  for (const PreparedClip& p : clips) {
    all.middleRows(r, p.unwrapped.rows()) = p.unwrapped;
    r += p.unwrapped.rows();
  }
  const ChannelStats st = channel_stats(all);
  m.channel_mean = st.mean;
  m.channel_std = (st.std.array() + 1e-6).matrix();
  step_stats(clips, m.step_mean_s, m.step_std_s);
  return m;
}

MotionMatrix periodic_lowpass(const MotionMatrix& cycle, double cutoff) {
  const Eigen::Index n = cycle.rows();
  MotionMatrix out = MotionMatrix::Zero(n, cycle.cols());
  if (cutoff <= 0) return cycle;
  for (Eigen::Index c = 0; c < cycle.cols(); ++c) {
    for (Eigen::Index k = 0; k <= n / 2; ++k) {
      double re = 0, im = 0;
      for (Eigen::Index t = 0; t < n; ++t) {
        const double a = 2 * kPi * static_cast<double>(k * t) / static_cast<double>(n);
        re += cycle(t, c) * std::cos(a);
        im -= cycle(t, c) * std::sin(a);
      }
      const double g = 1.0 / std::sqrt(1.0 + std::pow(static_cast<double>(k) / cutoff, 8.0));
      // Harmonics k and n - k are conjugate; fold both into one real term.
      const double scale = (k == 0 || 2 * k == n) ? 1.0 : 2.0;
      for (Eigen::Index t = 0; t < n; ++t) {
        const double a = 2 * kPi * static_cast<double>(k * t) / static_cast<double>(n);
        out(t, c) += g * scale * (re * std::cos(a) - im * std::sin(a)) / static_cast<double>(n);
      }
    }
  }
  return out;
}

StyleOffset train_offset(const ActionModel& model, const std::vector<const Motion*>& base,
                         const std::vector<const Motion*>& target, const std::string& to_style,
                         const TrainOptions& o) {
  if (base.empty() || target.empty())
    throw std::invalid_argument("training needs base and target clips");
  const Skeleton& skel = base.front()->skeleton;
  const std::vector<char> is_angle = angle_columns(skel);
  auto mean_over = [&](const std::vector<const Motion*>& clips, const char* side,
                       const std::vector<std::string>& names, int& count, double& step_s) {
    std::vector<MotionMatrix> cycles;
    std::vector<PreparedClip> prepared;
    for (size_t i = 0; i < clips.size(); ++i) {
      const std::string name = clip_name(side, i, names);
      prepared.push_back(prepare_clip(model, *clips[i], name, o.phi));
      if (prepared.back().seg.cycles.empty())
        throw std::runtime_error(name + " holds no complete cycle");
      for (MotionMatrix& w : warped_cycles(prepared.back(), model.samples_per_step))
        cycles.push_back(std::move(w));
    }
    double sd = 0;
    step_stats(prepared, step_s, sd);
    count = static_cast<int>(cycles.size());
    return mean_of_cycles(cycles, is_angle);
  };
  StyleOffset off;
  off.from_style = model.base_style;
  off.to_style = to_style;
  double base_step_s = 0;
  const MotionMatrix mb = mean_over(base, "base", o.base_names, off.base_cycles, base_step_s);
  const MotionMatrix mt =
      mean_over(target, "target", o.target_names, off.target_cycles, off.target_step_s);
  if (o.mask_joints.empty() || o.mask_joints == std::vector<std::string>{"default"})
    off.mask = default_mask(skel, true);
  else if (o.mask_joints == std::vector<std::string>{"paper"})
    off.mask = default_mask(skel, false);
  else
    off.mask = mask_from_joints(skel, o.mask_joints);
  MotionMatrix raw = MotionMatrix::Zero(mb.rows(), mb.cols());
  for (Eigen::Index c = 0; c < mb.cols(); ++c) {
    if (!off.mask[static_cast<size_t>(c)]) continue;
    for (Eigen::Index r = 0; r < mb.rows(); ++r) raw(r, c) = wrap_deg(mt(r, c) - mb(r, c));
  }
  off.cutoff_harmonics = o.cutoff_harmonics;
  if (o.cutoff_hz > 0) off.cutoff_harmonics = o.cutoff_hz * base_step_s * model.steps_per_cycle;
  off.gamma = periodic_lowpass(raw, off.cutoff_harmonics);
  return off;
}

}  // namespace restyle
