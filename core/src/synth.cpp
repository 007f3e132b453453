// SPDX-License-Identifier: MIT
#include "restyle/core/synth.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "restyle/core/angles.hpp"
#include "restyle/core/kinematics.hpp"

namespace restyle {
namespace {

constexpr double kTwoPi = 6.28318530717958647692;

enum JointId : int {
  kRoot,
  kHips,
  kSpine,
  kChest,
  kNeck,
  kHead,
  kShoulderL,
  kUpperArmL,
  kLowerArmL,
  kHandL,
  kShoulderR,
  kUpperArmR,
  kLowerArmR,
  kHandR,
  kUpperLegL,
  kLowerLegL,
  kFootL,
  kToesL,
  kUpperLegR,
  kLowerLegR,
  kFootR,
  kToesR,
  kJointCount,
};

// Index of each rotation angle inside a joint's Z, X, Y rotation channels.
constexpr int kZ = 0, kX = 1, kY = 2;

struct JointSpec {
  const char* name;
  int parent;
  double offset[3];
  // Rest rotation, Z X Y degrees: rounded circular means of the dataset's
  // normal walk, so the figure stands like the performer. Spine's triple sits
  // near the Z-X-Y gimbal lock (X ~ 84) because the rotation itself does
  // (about Rx(90) Rz(6)); it is kept constant so its ill-conditioned Z and Y
  // never swing. Hips is built from R_body instead (see hips_rotation).
  double rest[3];
  bool end_site;
};

const std::array<JointSpec, kJointCount> kJoints = {{
    {"joint_Root", -1, {0, 0, 0}, {0, 0, 0}, false},
    {"Hips", kRoot, {-0.73, 93.31, -2.0}, {0, 0, 0}, false},
    {"Spine", kHips, {15.74, 0, 0}, {94.8, 84.3, -94.2}, false},
    {"Chest", kSpine, {8.98, -0.41, 0}, {2.9, 1.1, 1.1}, false},
    {"Neck", kChest, {16.38, 0, 0}, {1.3, -1.7, 2.7}, false},
    {"Head", kNeck, {6.46, 0, 0}, {3.6, -0.7, -3.7}, true},
    {"Shoulder_L", kChest, {12.99, -0.24, 4.98}, {-89.6, -1.2, -70.8}, false},
    {"UpperArm_L", kShoulderL, {5.35, 0, 0}, {-69.1, 28.1, -13.0}, false},
    {"LowerArm_L", kUpperArmL, {24.33, 0, 0}, {3.6, 10.9, -24.1}, false},
    {"Hand_L", kLowerArmL, {22.29, 0, 0}, {7.4, 5.5, -5.3}, true},
    {"Shoulder_R", kChest, {12.99, -0.24, -4.98}, {87.8, 6.9, -72.4}, false},
    {"UpperArm_R", kShoulderR, {-5.35, 0, 0}, {-62.9, 27.6, -13.2}, false},
    {"LowerArm_R", kUpperArmR, {-24.33, 0, 0}, {2.9, 10.1, -20.7}, false},
    {"Hand_R", kLowerArmR, {-22.29, 0, 0}, {10.7, 5.4, -2.0}, true},
    {"UpperLeg_L", kHips, {-2.19, -6.47, 0}, {-177.9, -8.4, -8.4}, false},
    {"LowerLeg_L", kUpperLegL, {39.08, 0, 0}, {0, 0, 0}, false},
    {"Foot_L", kLowerLegL, {40.99, 0, 0}, {3.0, -0.7, -58.3}, false},
    {"Toes_L", kFootL, {11.75, 0, 0}, {-0.1, -0.2, -20.9}, true},
    {"UpperLeg_R", kHips, {-2.19, 6.47, 0}, {-179.1, 11.1, 170.4}, false},
    {"LowerLeg_R", kUpperLegR, {-39.08, 0, -0.04}, {0, 0, 0}, false},
    {"Foot_R", kLowerLegR, {-40.99, 0, 0}, {4.0, -0.8, -57.4}, false},
    {"Toes_R", kFootR, {-11.75, 0, 0}, {-0.1, -0.2, -23.4}, true},
}};

// The normal gait of one action. Signs follow the dataset's conventions, found
// with forward kinematics on its rest pose: on UpperLeg and UpperArm a positive
// Y swings the limb backwards, on LowerLeg a positive Y flexes the knee, on
// LowerArm a negative Y flexes the elbow, on Foot a positive Y points the toes
// down, on Chest and Head a positive Z pitches forward and X twists about the
// spine.
struct ActionGait {
  double cycle_s;          // cycle period at tempo 1
  double cycle_length_cm;  // distance covered per cycle at stride 1
  double hip_flex_deg;     // constant hip flexion added to the rest pose
  double hip_swing_deg;    // amplitude of the thigh swing
  double knee_min_deg;     // knee flexion at foot strike
  double knee_range_deg;   // extra flexion at the opposite strike
  double ankle_deg;        // ankle swing amplitude
  double arm_swing_deg;    // shoulder swing amplitude
  double elbow_swing_deg;  // elbow flexion swing amplitude
  double elbow_bend_deg;   // constant extra elbow flexion
  double lean_deg;         // constant chest pitch
  double chest_twist_deg;  // chest counter-rotation amplitude
  double pelvis_pitch_deg;
  double pelvis_yaw_deg;
  double pelvis_roll_deg;
  double sway_cm;  // lateral sway of the pelvis
};

// Walk: 110 cm/s as in the dataset's normal walks. Run: 360 cm/s, a knee
// flexion kept under the limit where the trailing foot would rise above its
// knee (the knee peaks at the opposite strike here, not in mid swing, because
// every signal is even in phase; see property (b)).
constexpr ActionGait kWalk = {kWalkCycleS, 117, 0, 15, 3, 36, 16, 18, 8, 0, 0, 5, 3, 6, 3, 2};
constexpr ActionGait kRun = {kRunCycleS, 264, 12, 20, 10, 44, 20, 26, 12, 55, 10, 8, -2, 8, 4, 2};

// The k = 2 share of the knee curve: small enough (0.06 of the range against
// 0.5 for k = 1) that the knee's angular speed keeps a single peak per step.
constexpr double kKneeSecondHarmonic = 0.06;
// Height of the toe and ankle joints over the sole when the foot is lowest.
constexpr double kFootClearanceCm = 3.0;

void check_finite(double v, const char* what) {
  if (!std::isfinite(v))
    throw std::invalid_argument(std::string("synth: ") + what + " is not finite");
}

const ActionGait& action_gait(const std::string& action) {
  if (action == "walk") return kWalk;
  if (action == "run") return kRun;
  throw std::invalid_argument("synth: unknown action '" + action + "' (known: walk, run)");
}

void check_style(const GaitStyle& s) {
  for (double v : {s.arm_swing, s.stride, s.trunk_lean_deg, s.tempo, s.knee_flex, s.head_pitch_deg,
                   s.elbow_bend_deg, s.hip_sway})
    check_finite(v, "a GaitStyle field");
  if (s.tempo <= 0) throw std::invalid_argument("synth: GaitStyle.tempo must be > 0");
}

// Rotation angles of every joint (Z, X, Y) plus the pelvis's body angles.
struct Angles {
  std::array<std::array<double, 3>, kJointCount> joint;
  double pelvis_roll = 0, pelvis_yaw = 0, pelvis_pitch = 0;
};

// Property (a)-(c): every angle is rest + terms in cos(2πkφ). A limb's left
// side runs at φ and its right side at φ + 0.5 with identical terms.
Angles gait_angles(const ActionGait& g, const GaitStyle& s, double phase) {
  Angles a;
  for (int j = 0; j < kJointCount; ++j)
    for (int k = 0; k < 3; ++k) a.joint[j][k] = kJoints[j].rest[k];

  const int legs[2][3] = {{kUpperLegL, kLowerLegL, kFootL}, {kUpperLegR, kLowerLegR, kFootR}};
  const int arms[2][2] = {{kUpperArmL, kLowerArmL}, {kUpperArmR, kLowerArmR}};
  for (int side = 0; side < 2; ++side) {
    const double p = phase + 0.5 * side;
    const double c1 = std::cos(kTwoPi * p), c2 = std::cos(2 * kTwoPi * p);
    // At this side's strike (c1 = 1) the thigh is forward, the knee nearly
    // straight, the toes up and the same-side arm back.
    a.joint[legs[side][0]][kY] += -g.hip_flex_deg - g.hip_swing_deg * s.stride * c1;
    a.joint[legs[side][1]][kY] +=
        s.knee_flex * (g.knee_min_deg + g.knee_range_deg * (0.5 - 0.5 * c1) -
                       g.knee_range_deg * kKneeSecondHarmonic * (c2 - 1));
    a.joint[legs[side][2]][kY] += -g.ankle_deg * s.stride * c1;
    a.joint[arms[side][0]][kY] += g.arm_swing_deg * s.arm_swing * c1;
    a.joint[arms[side][1]][kY] +=
        -g.elbow_bend_deg - s.elbow_bend_deg + g.elbow_swing_deg * s.arm_swing * c1;
  }
  const double c1 = std::cos(kTwoPi * phase);
  a.joint[kChest][kZ] += g.lean_deg + s.trunk_lean_deg;
  a.joint[kChest][kX] += g.chest_twist_deg * s.arm_swing * c1;
  // The neck undoes half the chest's twist so the head keeps looking ahead.
  a.joint[kNeck][kX] -= 0.5 * g.chest_twist_deg * s.arm_swing * c1;
  a.joint[kHead][kZ] += s.head_pitch_deg;

  // The left hip comes forward with the left leg (negative yaw, see the rest
  // pose's axes: Hips X is about the spine, Y about the lateral axis).
  a.pelvis_roll = g.pelvis_roll_deg * s.hip_sway * c1;
  a.pelvis_yaw = -g.pelvis_yaw_deg * s.stride * c1;
  a.pelvis_pitch = g.pelvis_pitch_deg;
  return a;
}

const int kZxy[3] = {2, 0, 1};

// R_up(heading) * R_body: the body stands up by Rz(90) (Bandai's bones point
// along local X), then rolls, yaws about the spine and pitches.
Eigen::Matrix3d hips_rotation(const Angles& a, double heading_deg) {
  return rotation_about(1, heading_deg) *
         matrix_from_euler(Eigen::Vector3d(90 + a.pelvis_roll, a.pelvis_yaw, a.pelvis_pitch), kZxy);
}

// The Hips Euler branch a Bandai take uses for this heading: X within ±90 of
// 0. (90, h, 0) and its twin (-90, 180 - h, 180) are the same rotation.
Eigen::Vector3d first_hips_hint(double heading_deg) {
  const double h = wrap_deg(heading_deg);
  if (std::cos(heading_deg * kTwoPi / 360.0) >= 0) return Eigen::Vector3d(90, h, 0);
  return Eigen::Vector3d(-90, wrap_deg(180 - h), 180);
}

void write_rotations(const Skeleton& sk, const Angles& a, const Eigen::Vector3d& hips_zxy,
                     double* frame) {
  for (int j = 0; j < kJointCount; ++j) {
    const int c = sk.joints[j].first_channel;
    for (int k = 0; k < 3; ++k) frame[c + 3 + k] = (j == kRoot) ? 0.0 : a.joint[j][k];
  }
  const int h = sk.joints[kHips].first_channel;
  for (int k = 0; k < 3; ++k) frame[h + 3 + k] = hips_zxy[k];
}

// Hips height as a0 + a2 cos(4πφ), fitted so that the lowest foot joint stays
// kFootClearanceCm over y = 0 through the cycle. The fit is heading-free
// (heading turns about y) and keeps the vertical speed zero at φ = 0, 0.5.
struct HeightFit {
  double a0 = 0, a2 = 0;
};

HeightFit fit_height(const Skeleton& sk, const ActionGait& g, const GaitStyle& s) {
  constexpr int kSamples = 64;
  std::vector<double> frame(static_cast<size_t>(sk.channel_count()), 0.0);
  for (const Joint& j : sk.joints)
    for (int k = 0; k < 3; ++k) frame[j.first_channel + k] = j.offset[k];
  const int h = sk.joints[kHips].first_channel;
  HeightFit fit;
  for (int i = 0; i < kSamples; ++i) {
    const double phase = static_cast<double>(i) / kSamples;
    const Angles a = gait_angles(g, s, phase);
    frame[h] = frame[h + 1] = frame[h + 2] = 0;
    const Eigen::Matrix3d r = hips_rotation(a, 0);
    write_rotations(sk, a, euler_from_matrix(r, kZxy, first_hips_hint(0)), frame.data());
    const Pose pose = forward_kinematics(sk, frame.data());
    double lowest = std::numeric_limits<double>::infinity();
    for (int j : {kFootL, kToesL, kFootR, kToesR}) lowest = std::min(lowest, pose.position[j].y());
    const double want = kFootClearanceCm - lowest;
    fit.a0 += want / kSamples;
    fit.a2 += 2.0 * want * std::cos(2 * kTwoPi * phase) / kSamples;
  }
  return fit;
}

// splitmix64: a tiny, well-mixed generator whose output is fixed by the
// seed on every platform (std:: distributions are not).
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
};

// Smooth noise per angle: three sines of random frequency (0.2 to 1.5 Hz, slow
// enough to look like a performer's variation, not jitter) and phase, scaled
// so that the sum has RMS `rms_deg`.
struct Wobble {
  static constexpr int kTerms = 3;
  double freq_hz[kTerms];
  double phase_rad[kTerms];
  double amp_deg;
  double at(double t_s) const {
    double v = 0;
    for (int k = 0; k < kTerms; ++k) v += std::sin(kTwoPi * freq_hz[k] * t_s + phase_rad[k]);
    return amp_deg * v;
  }
};

void validate(const SynthOptions& o) {
  action_gait(o.action);
  check_style(o.style);
  for (double v : {o.heading_deg, o.duration_s, o.fps, o.start_phase, o.noise_deg})
    check_finite(v, "a SynthOptions field");
  if (o.fps <= 0) throw std::invalid_argument("synth: fps must be > 0");
  if (o.duration_s < 0) throw std::invalid_argument("synth: duration_s must be >= 0");
  if (o.noise_deg < 0) throw std::invalid_argument("synth: noise_deg must be >= 0");
  if (o.duration_s * o.fps > 1e8) throw std::invalid_argument("synth: more than 1e8 frames");
}

}  // namespace

Skeleton bandai_like_skeleton() {
  Skeleton s;
  s.length_unit = "cm";
  s.up_axis = 1;
  int first = 0;
  for (const JointSpec& spec : kJoints) {
    Joint j;
    j.name = spec.name;
    j.parent = spec.parent;
    j.offset = Eigen::Vector3d(spec.offset[0], spec.offset[1], spec.offset[2]);
    j.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                  Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
    j.first_channel = first;
    first += 6;
    j.has_end_site = spec.end_site;
    s.joints.push_back(std::move(j));
  }
  return s;
}

double synth_cycle_s(const std::string& action, const GaitStyle& style) {
  const ActionGait& g = action_gait(action);
  check_style(style);
  return g.cycle_s / style.tempo;
}

double synth_phase(const SynthOptions& o, int frame) {
  return o.start_phase + frame / (o.fps * synth_cycle_s(o.action, o.style));
}

Motion synthesize_gait(const SynthOptions& o) {
  validate(o);
  const ActionGait& g = action_gait(o.action);
  Motion m;
  m.skeleton = bandai_like_skeleton();
  m.frame_time_s = 1.0 / o.fps;
  const Skeleton& sk = m.skeleton;
  const int frames = static_cast<int>(std::llround(o.duration_s * o.fps));
  const int channels = sk.channel_count();
  m.values = MotionMatrix::Zero(frames, channels);

  const HeightFit height = fit_height(sk, g, o.style);
  const Eigen::Matrix3d up = rotation_about(1, o.heading_deg);

  // One wobble per rotation angle below the root; Hips' three go on the body
  // angles so that the noise, too, is the same whatever the heading.
  std::vector<Wobble> wobble(static_cast<size_t>(kJointCount) * 3);
  SplitMix64 rng{o.seed};
  for (Wobble& w : wobble) {
    for (int k = 0; k < Wobble::kTerms; ++k) {
      w.freq_hz[k] = 0.2 + 1.3 * rng.uniform();
      w.phase_rad[k] = kTwoPi * rng.uniform();
    }
    w.amp_deg = o.noise_deg * std::sqrt(2.0 / Wobble::kTerms);
  }

  Eigen::Vector3d hint = first_hips_hint(o.heading_deg);
  for (int i = 0; i < frames; ++i) {
    double* row = m.values.row(i).data();
    const double phase = synth_phase(o, i);
    const double t = i * m.frame_time_s;
    Angles a = gait_angles(g, o.style, phase);
    if (o.noise_deg > 0) {
      for (int j = kHips + 1; j < kJointCount; ++j)
        for (int k = 0; k < 3; ++k) a.joint[j][k] += wobble[j * 3 + k].at(t);
      a.pelvis_roll += wobble[kHips * 3 + 0].at(t);
      a.pelvis_yaw += wobble[kHips * 3 + 1].at(t);
      a.pelvis_pitch += wobble[kHips * 3 + 2].at(t);
    }
    hint = euler_from_matrix(hips_rotation(a, o.heading_deg), kZxy, hint);
    write_rotations(sk, a, hint, row);
    for (int j = kHips + 1; j < kJointCount; ++j) {
      const int c = sk.joints[j].first_channel;
      for (int k = 0; k < 3; ++k) row[c + k] = sk.joints[j].offset[k];
    }
    // Root translation: progression along the heading (the body's local +Z
    // at heading 0), lateral sway towards the stance side, a bob per step.
    const double c1 = std::cos(kTwoPi * phase), c2 = std::cos(2 * kTwoPi * phase);
    const Eigen::Vector3d body(-g.sway_cm * o.style.hip_sway * c1, height.a0 + height.a2 * c2,
                               (phase - o.start_phase) * g.cycle_length_cm * o.style.stride);
    const Eigen::Vector3d world = up * body;
    const int h = sk.joints[kHips].first_channel;
    for (int k = 0; k < 3; ++k) row[h + k] = world[k];
  }
  return m;
}

MotionMatrix synth_style_offset(const std::string& action, const GaitStyle& base,
                                const GaitStyle& target, int samples) {
  const ActionGait& g = action_gait(action);
  check_style(base);
  check_style(target);
  if (samples <= 0) throw std::invalid_argument("synth: samples must be > 0");
  const Skeleton sk = bandai_like_skeleton();
  MotionMatrix out = MotionMatrix::Zero(samples, sk.channel_count());
  std::vector<double> fa(static_cast<size_t>(sk.channel_count())), fb(fa.size());
  for (int s = 0; s < samples; ++s) {
    const double phase = static_cast<double>(s) / samples;
    const Angles a = gait_angles(g, base, phase);
    const Angles b = gait_angles(g, target, phase);
    write_rotations(sk, a, euler_from_matrix(hips_rotation(a, 0), kZxy, first_hips_hint(0)),
                    fa.data());
    write_rotations(sk, b, euler_from_matrix(hips_rotation(b, 0), kZxy, first_hips_hint(0)),
                    fb.data());
    for (int j = kHips; j < kJointCount; ++j) {
      const int c = sk.joints[j].first_channel + 3;
      for (int k = 0; k < 3; ++k) out(s, c + k) = wrap_deg(fb[c + k] - fa[c + k]);
    }
  }
  return out;
}

namespace {
struct Preset {
  const char* name;
  GaitStyle style;
};
// Caricatures of the dataset-2 styles, each moving every parameter a little
// so that an offset exists on most joints. Fields in GaitStyle order:
// arm_swing, stride, trunk_lean_deg, tempo, knee_flex, head_pitch_deg,
// elbow_bend_deg, hip_sway.
const Preset kPresets[] = {
    {"normal", {1, 1, 0, 1, 1, 0, 0, 1}},
    {"active", {1.5, 1.2, -3, 1.15, 1.15, -4, 10, 0.9}},
    {"elderly", {0.4, 0.6, 14, 0.8, 0.75, 8, 15, 0.7}},
    {"exhausted", {0.5, 0.75, 10, 0.85, 0.8, 22, 0, 1.3}},
    {"feminine", {0.8, 0.85, -2, 1.05, 0.95, 0, 20, 1.8}},
    {"masculine", {1.2, 1.1, 3, 0.95, 1.0, -2, 8, 0.5}},
    {"youthful", {1.3, 1.1, -4, 1.1, 1.1, -6, 5, 1.1}},
};
}  // namespace

GaitStyle style_preset(const std::string& name) {
  for (const Preset& p : kPresets)
    if (name == p.name) return p.style;
  std::string known;
  for (const Preset& p : kPresets) known += std::string(known.empty() ? "" : ", ") + p.name;
  throw std::invalid_argument("synth: unknown style preset '" + name + "' (known: " + known + ")");
}

std::vector<std::string> style_preset_names() {
  std::vector<std::string> out;
  for (const Preset& p : kPresets) out.emplace_back(p.name);
  return out;
}

}  // namespace restyle
