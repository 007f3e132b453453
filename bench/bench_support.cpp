// SPDX-License-Identifier: MIT
#include "bench_support.hpp"

#include <cmath>
#include <cstddef>

#include "restyle/core/angles.hpp"
#include "restyle/core/segmentation.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"

namespace restyle::bench {
namespace {

constexpr double kPi = 3.14159265358979323846;

Motion synth(const std::string& action, const std::string& style, double heading_deg,
             double start_phase, double seconds, std::uint64_t seed) {
  SynthOptions o;
  o.action = action;
  o.style = style_preset(style);
  o.heading_deg = heading_deg;
  o.start_phase = start_phase;
  o.duration_s = seconds;
  o.fps = 30;
  o.noise_deg = 0.3;
  o.seed = seed;
  return synthesize_gait(o);
}

// Which side a CMU joint is on: -1 left, +1 right, 0 the middle.
int side_of(const std::string& name) {
  if (name.rfind("Left", 0) == 0 || name == "LHipJoint" || name == "LThumb") return -1;
  if (name.rfind("Right", 0) == 0 || name == "RHipJoint" || name == "RThumb") return 1;
  return 0;
}

struct GaitTerms {
  double rest = 0, a = 0, b = 0;
};

// Deterministic, different for every joint and axis; degrees.
GaitTerms terms(int joint, int axis, int side, double amplitude) {
  GaitTerms t;
  t.rest = static_cast<double>((joint * 13 + axis * 29) % 60) - 30.0;
  t.a = side == 0 ? 0.0 : amplitude * (5.0 + (joint * 7 + axis * 3) % 20);
  t.b = amplitude * (1.0 + (joint * 5 + axis) % 6);
  return t;
}

// Value of channel `c` (joint j) at gait phase `phi` (cycles).
double gait_value(const Skeleton& s, int c, double phi, double amplitude) {
  const int j = s.joint_of_channel(c);
  const Channel ch = s.channel_at(c);
  if (!is_rotation(ch)) return ch == Channel::kYposition ? 90.0 + 2.0 * std::cos(4 * kPi * phi) : 0;
  const int side = side_of(s.joints[static_cast<std::size_t>(j)].name);
  const GaitTerms t = terms(j, channel_axis(ch), side, amplitude);
  // The right side runs half a cycle after the left.
  const double p = side > 0 ? phi + 0.5 : phi;
  return wrap_deg(t.rest + t.a * std::cos(2 * kPi * p) + t.b * std::cos(4 * kPi * p));
}

ActionModel cmu_action(const Skeleton& s, const std::string& name, double cycle_s,
                       double amplitude) {
  ActionModel a;
  a.name = name;
  a.base_style = "normal";
  a.steps_per_cycle = 2;
  a.samples_per_step = 32;
  const int rows = a.cycle_samples();
  const int cols = s.channel_count();
  a.reference_cycle = MotionMatrix::Zero(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      a.reference_cycle(r, c) = gait_value(s, c, static_cast<double>(r) / rows, amplitude);
  a.boundary_poses = MotionMatrix::Zero(2, cols);
  a.boundary_poses.row(0) = a.reference_cycle.row(0);
  a.boundary_poses.row(1) = a.reference_cycle.row(a.samples_per_step);
  a.channel_mean = a.reference_cycle.colwise().mean().transpose();
  a.channel_std = Eigen::VectorXd(cols);
  for (int c = 0; c < cols; ++c) {
    const double m = a.channel_mean[c];
    double v = 0;
    for (int r = 0; r < rows; ++r)
      v += (a.reference_cycle(r, c) - m) * (a.reference_cycle(r, c) - m);
    a.channel_std[c] = std::sqrt(v / rows) + 1e-6;
  }
  a.phi_channels = default_phi_channels(s);
  a.step_period_s = cycle_s / 2;
  a.step_mean_s = cycle_s / 2;
  a.step_std_s = 0.03;
  StyleOffset o;
  o.from_style = "normal";
  o.to_style = "elderly";
  o.mask = default_mask(s);
  o.gamma = MotionMatrix::Zero(rows, cols);
  for (int c = 0; c < cols; ++c) {
    if (!o.mask[static_cast<std::size_t>(c)]) continue;
    for (int r = 0; r < rows; ++r)
      o.gamma(r, c) = 4.0 + 3.0 * std::cos(2 * kPi * r / rows + 0.1 * c);
  }
  o.cutoff_harmonics = 8;
  o.base_cycles = 4;
  o.target_cycles = 4;
  o.target_step_s = cycle_s / 2 * 1.2;
  a.offsets.push_back(std::move(o));
  return a;
}

}  // namespace

StyleLibrary bandai_library(double seconds) {
  StyleLibrary lib;
  lib.skeleton = bandai_like_skeleton();
  const TrainOptions opts;
  struct Take {
    double heading_deg, start_phase;
  };
  const Take takes[] = {{0, 0.0}, {180, 0.37}};
  const auto train = [&](const std::string& action, const std::vector<std::string>& styles) {
    std::vector<Motion> base_clips;
    std::uint64_t seed = 1;
    for (const Take& t : takes)
      base_clips.push_back(synth(action, "normal", t.heading_deg, t.start_phase, seconds, seed++));
    std::vector<const Motion*> base;
    for (const Motion& m : base_clips) base.push_back(&m);
    ActionModel a = build_action_model(action, "normal", base, opts);
    for (const std::string& style : styles) {
      std::vector<Motion> target_clips;
      for (const Take& t : takes)
        target_clips.push_back(
            synth(action, style, t.heading_deg, t.start_phase + 0.11, seconds, seed++));
      std::vector<const Motion*> target;
      for (const Motion& m : target_clips) target.push_back(&m);
      a.offsets.push_back(train_offset(a, base, target, style, opts));
    }
    lib.actions.push_back(std::move(a));
  };
  train("walk", {"elderly", "active"});
  train("run", {"elderly"});
  return lib;
}

Motion bandai_walk(double seconds, double start_phase, std::uint64_t seed) {
  return synth("walk", "normal", 30, start_phase, seconds, seed);
}

Skeleton cmu_skeleton() {
  struct Spec {
    const char* name;
    int parent;
  };
  static const Spec kJoints[] = {{"Hips", -1},
                                 {"LHipJoint", 0},
                                 {"LeftUpLeg", 1},
                                 {"LeftLeg", 2},
                                 {"LeftFoot", 3},
                                 {"LeftToeBase", 4},
                                 {"RHipJoint", 0},
                                 {"RightUpLeg", 6},
                                 {"RightLeg", 7},
                                 {"RightFoot", 8},
                                 {"RightToeBase", 9},
                                 {"LowerBack", 0},
                                 {"Spine", 11},
                                 {"Spine1", 12},
                                 {"Neck", 13},
                                 {"Neck1", 14},
                                 {"Head", 15},
                                 {"LeftShoulder", 13},
                                 {"LeftArm", 17},
                                 {"LeftForeArm", 18},
                                 {"LeftHand", 19},
                                 {"LeftFingerBase", 20},
                                 {"LeftHandIndex1", 21},
                                 {"LThumb", 20},
                                 {"RightShoulder", 13},
                                 {"RightArm", 24},
                                 {"RightForeArm", 25},
                                 {"RightHand", 26},
                                 {"RightFingerBase", 27},
                                 {"RightHandIndex1", 28},
                                 {"RThumb", 27}};
  Skeleton s;
  int channel = 0;
  for (const Spec& spec : kJoints) {
    Joint j;
    j.name = spec.name;
    j.parent = spec.parent;
    j.offset = {spec.parent < 0 ? 0.0 : 1.0, spec.parent < 0 ? 0.0 : -2.0, 0.5};
    if (spec.parent < 0)
      j.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition};
    for (Channel c : {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation})
      j.channels.push_back(c);
    j.first_channel = channel;
    channel += static_cast<int>(j.channels.size());
    s.joints.push_back(std::move(j));
  }
  for (Joint& j : s.joints) {
    bool leaf = true;
    for (const Joint& k : s.joints)
      if (&k != &j && k.parent >= 0 && s.joints[static_cast<std::size_t>(k.parent)].name == j.name)
        leaf = false;
    if (leaf) {
      j.has_end_site = true;
      j.end_site = {0, -1, 0};
    }
  }
  s.length_unit = "cm";
  s.up_axis = 1;
  return s;
}

Motion cmu_gait(double seconds, double fps, double cycle_s, double amplitude, double start_phase) {
  Motion m;
  m.skeleton = cmu_skeleton();
  m.frame_time_s = 1.0 / fps;
  const int frames = static_cast<int>(std::lround(seconds * fps));
  const int cols = m.skeleton.channel_count();
  m.values = MotionMatrix::Zero(frames, cols);
  for (int i = 0; i < frames; ++i) {
    const double phi = start_phase + i / fps / cycle_s;
    for (int c = 0; c < cols; ++c) m.values(i, c) = gait_value(m.skeleton, c, phi, amplitude);
    m.values(i, 2) = 120.0 * i / fps;  // moving forward along Z
  }
  return m;
}

StyleLibrary cmu_library() {
  StyleLibrary lib;
  lib.skeleton = cmu_skeleton();
  lib.actions.push_back(cmu_action(lib.skeleton, "walk", 32.0 / 30.0, 1.0));
  lib.actions.push_back(cmu_action(lib.skeleton, "run", 22.0 / 30.0, 1.6));
  return lib;
}

std::size_t subject_state_bytes(const SubjectState& s) {
  const auto bytes = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  std::size_t n = sizeof(SubjectState);
  if (s.style.capacity() > 15) n += s.style.capacity() + 1;
  n += bytes(s.memory) + bytes(s.scratch) + bytes(s.tracks);
  return n;
}

std::vector<float> float_frames(const Motion& m) {
  std::vector<float> out(static_cast<std::size_t>(m.values.size()));
  for (Eigen::Index i = 0; i < m.values.size(); ++i)
    out[static_cast<std::size_t>(i)] = static_cast<float>(m.values.data()[i]);
  return out;
}

}  // namespace restyle::bench
