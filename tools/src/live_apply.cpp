// SPDX-License-Identifier: MIT
#include "restyle/tools/live_apply.hpp"

#include <cmath>
#include <stdexcept>

#include "restyle/core/live_filter.hpp"

namespace restyle::tools {

Motion restyle_live(const StyleLibrary& library, const Motion& clip,
                    const std::vector<StyleWeight>& styles, const std::string& action,
                    const LiveOptions& options) {
  if (styles.size() != 1) throw UsageError("--mode live takes one style (mixes are offline only)");
  StyleLibrary lib = library;
  if (!action.empty()) {
    // A named action: the filter tracks that action alone.
    const ActionModel* a = library.find_action(action);
    if (!a) {
      throw std::invalid_argument(
          "the library has no action '" + action + "'" +
          it_has(library.actions,
                 [](const ActionModel& m) -> const std::string& { return m.name; }));
    }
    lib.actions = {*a};
  }
  const LiveModel model = LiveModel::compile(lib, options);
  SubjectState state = make_subject_state(model);
  const float weight = static_cast<float>(styles.front().weight);
  if (!std::isfinite(weight))
    throw UsageError("weight " + std::to_string(styles.front().weight) +
                     " is not a finite number of a float's range");
  if (!set_style(model, state, styles.front().style, weight, 0)) {
    throw std::invalid_argument(
        "the library has no style '" + styles.front().style + "'" +
        it_has(model.style_names(), [](const std::string& s) -> const std::string& { return s; }));
  }
  Motion out = clip;
  const int channels = clip.channel_count();
  std::vector<float> in_f(static_cast<size_t>(channels)), out_f(static_cast<size_t>(channels));
  for (int t = 0; t < clip.frame_count(); ++t) {
    for (int c = 0; c < channels; ++c)
      in_f[static_cast<size_t>(c)] = static_cast<float>(clip.values(t, c));
    const auto time_us = static_cast<std::int64_t>(std::llround(t * clip.frame_time_s * 1e6));
    process(model, state, time_us, in_f.data(), out_f.data());
    // Only what the filter changed is replaced, so untouched channels keep
    // their full double precision.
    for (int c = 0; c < channels; ++c)
      if (out_f[static_cast<size_t>(c)] != in_f[static_cast<size_t>(c)])
        out.values(t, c) =
            clip.values(t, c) + (out_f[static_cast<size_t>(c)] - in_f[static_cast<size_t>(c)]);
  }
  return out;
}

}  // namespace restyle::tools
