// SPDX-License-Identifier: MIT
#pragma once

#include <string>
#include <vector>

#include "restyle/core/motion.hpp"

namespace restyle {

// " (it has: a, b)", or " (it has: none)": what an error about an unknown
// name offers instead, `name(item)` for each of `items`.
template <class Items, class Name>
std::string it_has(const Items& items, Name name) {
  std::string known;
  for (const auto& item : items) known += (known.empty() ? "" : ", ") + std::string(name(item));
  return " (it has: " + (known.empty() ? std::string("none") : known) + ")";
}

// Γ for one (action, from-style, to-style): the style offset on the canonical
// cycle timeline (paper eq. 11-12, averaged over every training cycle and
// low-pass filtered). Immutable once trained.
struct StyleOffset {
  std::string from_style;
  std::string to_style;
  // (steps_per_cycle * samples_per_step) x channels, degrees. Row k is canonical
  // phase k; the cycle is periodic (row 0 follows the last row). Channels
  // outside `mask` and every translation channel are 0.
  MotionMatrix gamma;
  std::vector<char> mask;       // per channel: 1 = offset applied
  double cutoff_harmonics = 0;  // low-pass cutoff, harmonics of the cycle (see docs)
  int base_cycles = 0;          // cycles averaged on each side
  int target_cycles = 0;
  double target_step_s = 0;  // mean step duration of the target style, seconds
};

// What the library knows of one action performed in its base style.
struct ActionModel {
  std::string name;           // "walk", "run", ...
  std::string base_style;     // the style every offset of this action starts from
  int steps_per_cycle = 2;    // K: 2 for walk and run (left and right), 1 for a jump
  int samples_per_step = 32;  // N: canonical samples per step
  // Circular mean base cycle, (K*N) x channels, degrees in [-180, 180).
  MotionMatrix reference_cycle;
  // Mean pose at each boundary parity, K x channels, degrees in [-180, 180).
  MotionMatrix boundary_poses;
  // Normalisation of every channel for the net velocity Φ (paper eq. 4-7).
  Eigen::VectorXd channel_mean;
  Eigen::VectorXd channel_std;
  std::vector<char> phi_channels;  // per channel: 1 = counted in Φ
  double step_period_s = 0;        // autocorrelation step period of the base style
  double step_mean_s = 0;          // boundary-to-boundary duration, mean and spread
  double step_std_s = 0;
  std::vector<StyleOffset> offsets;

  int cycle_samples() const { return steps_per_cycle * samples_per_step; }
  const StyleOffset* find_offset(const std::string& to_style) const;
};

// Every action and style the daemon can serve, for one skeleton layout.
struct StyleLibrary {
  Skeleton skeleton;
  std::vector<ActionModel> actions;

  const ActionModel* find_action(const std::string& name) const;
  ActionModel* find_action(const std::string& name);
};

}  // namespace restyle
