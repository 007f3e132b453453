// SPDX-License-Identifier: MIT
#pragma once

#include <string>
#include <vector>

#include "restyle/core/segmentation.hpp"
#include "restyle/core/style_model.hpp"

namespace restyle {

// What training needs to know beyond the clips. Defaults are the ones the
// Bandai measurements in docs/QUALITY.md were made with.
struct TrainOptions {
  int steps_per_cycle = 2;    // K: 2 for walk and run, 1 for a jump
  int samples_per_step = 32;  // N
  // Low-pass cutoff of Γ in harmonics of the cycle: a component that repeats
  // k times per cycle passes when k is well below this (order-4 Butterworth
  // magnitude, zero phase, periodic). For a cycle of T seconds a cutoff of
  // c harmonics is c / T Hz; `cutoff_hz` > 0 overrides it with Hz of the
  // base style's mean cycle.
  double cutoff_harmonics = 8.0;
  double cutoff_hz = 0.0;
  // Joints whose rotation channels get the offset, by name. Empty or
  // {"default"}: spine, arms, legs and head; {"paper"}: the paper's spine,
  // arms and legs without the head (see default_mask()). The root and the
  // joint carrying the global heading are never offset.
  std::vector<std::string> mask_joints;
  PhiOptions phi;
  // What errors call the clips, in the order given (their files, say);
  // a clip past the end is "base clip 2", "target clip 1" and so on.
  std::vector<std::string> base_names, target_names;
};

// Per channel, 1 where the default mask offsets: rotation channels of joints
// whose names say spine, chest, neck, torso, shoulder, arm, hand, elbow, wrist,
// clavicle, collar, leg, thigh, knee, shin, foot, ankle, toe or hip joint, and
// head when `with_head`; never the root joint nor the first joint below it.
// The paper leaves the head out; on the Bandai walks the head carries much of
// the elderly and exhausted styles (docs/QUALITY.md measures both), so the
// default keeps it in.
std::vector<char> default_mask(const Skeleton& s, bool with_head = true);
// The rotation channels of the named joints; throws std::invalid_argument
// naming a joint the skeleton lacks.
std::vector<char> mask_from_joints(const Skeleton& s, const std::vector<std::string>& joints);

// A clip prepared for training: its angles unwrapped and cut into cycles.
struct PreparedClip {
  std::string name;  // for messages
  MotionMatrix unwrapped;
  double fps = 30;
  Segmentation seg;
};

// Builds the base-style model of one action from one or more base clips:
// step period, parity reference and boundary poses, channel statistics,
// step-duration statistics and the mean reference cycle. Throws
// std::runtime_error naming the clip when a clip holds no complete cycle.
ActionModel build_action_model(const std::string& action, const std::string& base_style,
                               const std::vector<const Motion*>& base, const TrainOptions& options);

// Cuts a clip into cycles the way `model` does (its step period and parity).
PreparedClip prepare_clip(const ActionModel& model, const Motion& clip, const std::string& name,
                          const PhiOptions& phi = {});

// Γ for base -> target: circular mean over every cycle of every target clip
// minus the same of the base clips, wrapped, low-pass filtered around the
// periodic cycle, zero outside the mask (paper eq. 10-12, with the noise
// term e reduced by averaging all cycles instead of one).
StyleOffset train_offset(const ActionModel& model, const std::vector<const Motion*>& base,
                         const std::vector<const Motion*>& target, const std::string& to_style,
                         const TrainOptions& options);

// Zero-phase periodic low-pass of each column of a cycle (rows = samples):
// DFT, multiply harmonic k by 1 / sqrt(1 + (k / cutoff)^8), inverse DFT.
MotionMatrix periodic_lowpass(const MotionMatrix& cycle, double cutoff_harmonics);

}  // namespace restyle
