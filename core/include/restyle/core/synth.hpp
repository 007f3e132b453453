// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "restyle/core/motion.hpp"
#include "restyle/core/skeleton.hpp"

namespace restyle {

// A deterministic synthetic gait: the project's test oracle (styles whose
// offset Γ is known exactly) and the demo's data when no capture is at hand.
//
// Phase convention. The gait phase φ counts cycles (one cycle = two steps).
// φ = 0 (mod 1) is the left foot strike: left leg forward, right leg behind.
// φ = 0.5 is the right foot strike, the mirror pose. At tempo 1 a walk cycle
// lasts kWalkCycleS (32 frames at 30 fps, a step 16 frames), a run cycle
// kRunCycleS (22 frames, a step 11 frames); a style's tempo divides both.
//
// Properties the tests of the method rely on (noise_deg = 0):
//  (a) every rotation channel of every joint below Hips is rest + f(style, φ),
//      so the difference between two styles is a function of φ alone, the same
//      in every cycle whatever the tempo, heading, fps or start phase;
//  (b) those channels are sums of cos(2πkφ) terms (k = 1, 2, the k = 2 term at
//      most a sixth of the k = 1 term), so every angular velocity vanishes at
//      φ = 0 and 0.5 and the summed (normalised or not) angular speed has its
//      only minima there;
//  (c) the right arm and leg repeat the left ones half a cycle later, channel
//      by channel (right(φ + 0.5) - rest_right = left(φ) - rest_left);
//  (d) the global rotation of Hips is R_up(heading) * R_body(φ), and only Hips
//      (rotation and translation) depends on the heading.
// With the Bandai rest pose, the global Hips rotation at heading 0 has Z,X,Y
// Euler angles near (90, 0, 0) and heading is added to its X angle; headings
// near ±90 therefore sit at the Z-X-Y gimbal lock (X = ±90), where the Hips Z
// and Y channels swing widely, exactly as a captured take would.

inline constexpr double kWalkCycleS = 32.0 / 30.0;
inline constexpr double kRunCycleS = 22.0 / 30.0;

// The Bandai-Namco dataset-2 layout: joint_Root, Hips and 20 joints below, in
// file order; every joint has the 6 channels Xposition Yposition Zposition
// Zrotation Xrotation Yrotation (Euler order Z, X, Y); Y up; centimetres.
// Offsets are those of the dataset's walk takes, rounded to 0.01 cm; bones
// point along each joint's local ±X. Allocates.
Skeleton bandai_like_skeleton();

// How a style changes the gait. Every factor is relative to the action's
// normal gait (1 = normal); angles are offsets in degrees.
struct GaitStyle {
  double arm_swing = 1;       // shoulder swing, elbow swing and chest counter-twist
  double stride = 1;          // hip flexion range, pelvis yaw, and the cycle length
  double trunk_lean_deg = 0;  // chest pitch, positive = forward
  double tempo = 1;           // step rate (> 0); the cycle period is divided by it
  double knee_flex = 1;       // scales the whole knee flexion curve
  double head_pitch_deg = 0;  // head pitch, positive = nodding forward (down)
  double elbow_bend_deg = 0;  // extra elbow flexion, both arms
  double hip_sway = 1;        // pelvis roll and lateral sway
};

struct SynthOptions {
  std::string action = "walk";  // "walk" or "run"
  GaitStyle style;
  double heading_deg = 0;  // walking direction about +Y; 0 = towards +Z, 90 = towards +X
  double duration_s = 10;  // frame count = round(duration_s * fps)
  double fps = 30;
  double start_phase = 0;  // gait phase of frame 0, in cycles
  double noise_deg = 0;    // RMS of a smooth pseudo-random wobble on every rotation
  std::uint64_t seed = 1;  // seeds the wobble
};

// The gait as a Motion on bandai_like_skeleton(): joint_Root channels all 0,
// position channels below Hips equal to the offsets (as in Bandai), Hips
// translation moving along the heading at stride * tempo times the action's
// normal speed with a bob at twice the cycle rate, feet kept near y = 0.
// Deterministic: equal options give bit-identical output. Allocates.
// Throws std::invalid_argument for an unknown action, fps <= 0, duration_s < 0,
// tempo <= 0, noise_deg < 0 or a non-finite number.
Motion synthesize_gait(const SynthOptions& options);

// Gait phase (cycles, not wrapped) of frame `frame` of synthesize_gait(options).
double synth_phase(const SynthOptions& options, int frame);

// Cycle period in seconds of `action` in `style` (kWalkCycleS or kRunCycleS
// divided by style.tempo). Throws std::invalid_argument like synthesize_gait.
double synth_cycle_s(const std::string& action, const GaitStyle& style);

// The exact style offset from `base` to `target` for `action`: samples x
// channels, row s at phase s / samples, degrees. Rotation channels below Hips
// hold target - base (property (a)); Hips rotation channels hold the difference
// of the heading-0 Euler angles (pelvis sway); joint_Root and every position
// channel are 0. Noise-free. Allocates.
MotionMatrix synth_style_offset(const std::string& action, const GaitStyle& base,
                                const GaitStyle& target, int samples);

// Named styles after the Bandai dataset-2 ones: "normal", "active", "elderly",
// "exhausted", "feminine", "masculine", "youthful". Throws
// std::invalid_argument naming the known presets for any other name.
GaitStyle style_preset(const std::string& name);
std::vector<std::string> style_preset_names();

}  // namespace restyle
