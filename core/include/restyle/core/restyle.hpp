// SPDX-License-Identifier: MIT
#pragma once

#include <string>
#include <vector>

#include "restyle/core/style_model.hpp"

namespace restyle {

// One style of a mix and its weight (eq. 3: styles add as a weighted sum).
// Negative weights and weights above 1 are allowed.
struct StyleWeight {
  std::string style;
  double weight = 1.0;
};

enum class Method {
  kGamma,        // output = input + sum w_i Γ_i(phase)   (eq. 13)
  kInterpolate,  // output = input + w (target mean cycle - input), circular (eq. 14-15)
};

struct ApplyOptions {
  Method method = Method::kGamma;
  // Frames before the first and after the last boundary (partial cycles)
  // continue the phase at the mean step duration; the offset fades in and
  // out there over at most `fade_steps` steps (raised cosine).
  double fade_steps = 1.0;
};

// Result of an offline restyle.
struct ApplyReport {
  std::string action;
  int cycles = 0;
  int boundaries = 0;
  double max_offset_deg = 0;  // the largest change of any value, all styles together
};

// Restyles a whole clip offline: the clip is cut into cycles with the
// model's step period and parity, Γ is warped back onto each cycle by its
// own boundaries (seam-free: Γ is periodic and the phase is continuous).
// Only rotation channels inside each offset's mask change; root translation
// and heading never do. Throws std::invalid_argument for an unknown style and
// std::runtime_error when the clip holds no gait boundary.
Motion restyle_offline(const ActionModel& model, const Motion& clip,
                       const std::vector<StyleWeight>& styles, const ApplyOptions& options,
                       ApplyReport* report = nullptr);

// Every action's distance to the clip: the RMS over its Φ channels and the
// canonical cycle of the wrapped difference between the clip's mean cycle
// and the action's base reference cycle, in degrees; infinity for an action
// that finds no cycle in the clip. In library order.
std::vector<double> action_distances(const StyleLibrary& library, const Motion& clip);

// The action of `library` whose base cycle is nearest the clip's own mean
// cycle, from its action_distances(); "" when no action finds a cycle.
std::string recognise_action(const StyleLibrary& library, const std::vector<double>& distances);

}  // namespace restyle
