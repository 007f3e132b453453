// SPDX-License-Identifier: MIT
// Action switches on real takes (issue 3, acceptance "action recognition"): a
// stream of a walk, then a run, then a walk again, all in the normal style,
// through the live filter with a library that holds both actions. The labels
// must be right on >= 95 % of the frames more than one step from a switch,
// and the output must not jump at a switch: its jerk over +-1 s around each
// switch at most 1.2 times the input's over the same frames and channels.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "restyle/core/angles.hpp"
#include "restyle/core/live_filter.hpp"
#include "restyle/core/score.hpp"
#include "restyle/core/train.hpp"
#include "restyle/io/bvh.hpp"
#include "support/test_support.hpp"

namespace restyle {
namespace {

constexpr int kFade = 8;              // frames of the input crossfade at a splice
constexpr double kJerkWindowS = 1.0;  // the switch window: +-1 s around the switch
constexpr double kJerkLimit = 1.2;
constexpr double kLabelShare = 0.95;

std::string take_path(const std::string& dir, const std::string& action, const std::string& style,
                      int take) {
  char name[96];
  std::snprintf(name, sizeof name, "/dataset-2_%s_%s_%03d.bvh", action.c_str(), style.c_str(),
                take);
  return dir + name;
}

// Squared z-distance of frame i of `a` to frame j of `b` on the Φ channels
// (wrapped angle differences, the walk model's channel spread).
double pose_distance(const ActionModel& norm, const Motion& a, int i, const Motion& b, int j) {
  double d = 0;
  for (int c = 0; c < a.channel_count(); ++c) {
    if (!norm.phi_channels[static_cast<size_t>(c)]) continue;
    const double e = wrap_deg(a.values(i, c) - b.values(j, c)) / norm.channel_std[c];
    d += e * e;
  }
  return d;
}

// The stream so far and where its switches are.
struct Spliced {
  Motion motion;
  std::vector<int> switches;  // first frame of each new part (middle of the crossfade)
  std::vector<int> part_start;
};

// Appends `b` to `s` the way a performer changes gait: the pair of frames
// (i near the end of the stream, j near the start of b) whose next kFade
// frames match best in pose is chosen, the stream is cut after i + kFade,
// and over those kFade frames the angles are crossfaded (raised cosine, on
// the short arc) from the stream's own frames into b's. The root and Hips
// translations of b are shifted to continue the stream's. The switch is the
// middle of the crossfade.
void append_part(Spliced& s, const Motion& b, const ActionModel& norm, int search_end_frames,
                 int search_start_frames) {
  if (s.motion.frame_count() == 0) {
    s.motion = b;
    s.part_start.push_back(0);
    return;
  }
  const Motion& a = s.motion;
  const int na = a.frame_count(), nb = b.frame_count();
  const int i_lo = std::max(s.part_start.back() + 1, na - kFade - search_end_frames);
  int best_i = na - kFade, best_j = 0;
  double best = 1e300;
  for (int i = i_lo; i + kFade <= na; ++i)
    for (int j = 0; j < search_start_frames && j + kFade < nb; ++j) {
      double d = 0;
      for (int k = 0; k < kFade; ++k) d += pose_distance(norm, a, i + k, b, j + k);
      if (d < best) {
        best = d;
        best_i = i;
        best_j = j;
      }
    }
  const std::vector<int> rot = rotation_columns(a.skeleton);
  std::vector<char> is_rot(static_cast<size_t>(a.channel_count()), 0);
  for (int c : rot) is_rot[static_cast<size_t>(c)] = 1;
  MotionMatrix bv = b.values;
  // Root and Hips translation continue from the stream's frame best_i.
  for (int c = 0; c < a.channel_count(); ++c) {
    if (is_rot[static_cast<size_t>(c)] || c >= a.skeleton.joints[2].first_channel) continue;
    bv.col(c).array() += a.values(best_i, c) - b.values(best_j, c);
  }
  const int rows = best_i + kFade + (nb - best_j - kFade);
  MotionMatrix v(rows, a.channel_count());
  v.topRows(best_i) = a.values.topRows(best_i);
  for (int k = 0; k < kFade; ++k) {
    const double w = 0.5 - 0.5 * std::cos(3.14159265358979323846 * (k + 0.5) / kFade);
    for (int c = 0; c < a.channel_count(); ++c) {
      const double x = a.values(best_i + k, c), y = bv(best_j + k, c);
      v(best_i + k, c) = is_rot[static_cast<size_t>(c)] ? x + w * wrap_deg(y - x) : x + w * (y - x);
    }
  }
  v.bottomRows(nb - best_j - kFade) = bv.bottomRows(nb - best_j - kFade);
  s.motion.values = v;
  s.switches.push_back(best_i + kFade / 2);
  s.part_start.push_back(best_i + kFade);
}

struct Measured {
  int scored = 0, right = 0;
  int run_scored = 0, run_right = 0;        // of those, the frames of the run part
  std::vector<double> jerk_ratio;           // per switch: output / input over the window
  double steady_ratio = 0;                  // the same away from every switch window
  double window_step = 0, steady_step = 0;  // largest per-frame offset change, degrees
  std::vector<int> label_lag;  // per switch: first frame labelled the new action, minus the switch
};

class LiveSwitch : public ::testing::TestWithParam<std::string> {
 protected:
  static void SetUpTestSuite() {
    dir_ = test::shared_data("bandai-2");
    if (dir_.empty()) return;
    for (const char* action : {"walk", "run"}) {
      std::vector<const Motion*> base;
      for (int t : {1, 3, 5}) base.push_back(&load(action, "normal", t));
      base_[action] = build_action_model(action, "normal", base, TrainOptions{});
    }
  }
  static void TearDownTestSuite() {
    clips_.clear();
    base_.clear();
  }
  static const Motion& load(const std::string& action, const std::string& style, int take) {
    const std::string p = take_path(dir_, action, style, take);
    auto it = clips_.find(p);
    if (it == clips_.end()) it = clips_.emplace(p, io::read_bvh(p)).first;
    return it->second;
  }

  // walk, run, walk; normal style; train takes 1, 3, 5 -> `style`.
  static StyleLibrary library(const std::string& style) {
    StyleLibrary lib;
    lib.skeleton = load("walk", "normal", 1).skeleton;
    for (const char* action : {"walk", "run"}) {
      ActionModel a = base_[action];
      std::vector<const Motion*> base, target;
      for (int t : {1, 3, 5}) {
        base.push_back(&load(action, "normal", t));
        target.push_back(&load(action, style, t));
      }
      a.offsets.push_back(train_offset(a, base, target, style, TrainOptions{}));
      lib.actions.push_back(std::move(a));
    }
    return lib;
  }

  static std::string dir_;
  static std::map<std::string, Motion> clips_;
  static std::map<std::string, ActionModel> base_;
};
std::string LiveSwitch::dir_;
std::map<std::string, Motion> LiveSwitch::clips_;
std::map<std::string, ActionModel> LiveSwitch::base_;

// Runs the live filter over `in` frame by frame (capture times as
// restyle_live stamps them) and measures labels and jerk around the switches.
Measured measure(const StyleLibrary& lib, const std::string& style, const Spliced& in,
                 const std::vector<int>& truth_action) {
  const LiveModel model = LiveModel::compile(lib);
  SubjectState state = make_subject_state(model);
  EXPECT_TRUE(set_style(model, state, style, 1.0f, 0.0f));
  const Motion& m = in.motion;
  const int n = m.frame_count(), C = m.channel_count();
  Motion out = m;
  std::vector<int> label(static_cast<size_t>(n));
  std::vector<float> fi(static_cast<size_t>(C)), fo(static_cast<size_t>(C));
  Motion in_f = m;  // the input as the filter saw it (floats)
  for (int t = 0; t < n; ++t) {
    for (int c = 0; c < C; ++c) fi[static_cast<size_t>(c)] = static_cast<float>(m.values(t, c));
    const auto time_us = static_cast<std::int64_t>(std::llround(t * m.frame_time_s * 1e6));
    label[static_cast<size_t>(t)] = process(model, state, time_us, fi.data(), fo.data()).action;
    for (int c = 0; c < C; ++c) {
      in_f.values(t, c) = fi[static_cast<size_t>(c)];
      out.values(t, c) = fo[static_cast<size_t>(c)];
    }
  }

  Measured r;
  // Labels, more than one step (of the action on that side) from a switch.
  for (int t = 0; t < n; ++t) {
    bool near = false;
    for (size_t k = 0; k < in.switches.size(); ++k) {
      const int sw = in.switches[k];
      const double before_s = lib.actions[static_cast<size_t>(truth_action[k])].step_mean_s;
      const double after_s = lib.actions[static_cast<size_t>(truth_action[k + 1])].step_mean_s;
      const double dt_s = (t - sw) * m.frame_time_s;
      near = near || (dt_s < 0 ? -dt_s <= before_s : dt_s <= after_s);
    }
    if (near) continue;
    size_t part = 0;
    while (part < in.switches.size() && t >= in.switches[part]) ++part;
    const bool ok = label[static_cast<size_t>(t)] == truth_action[part];
    ++r.scored;
    r.right += ok ? 1 : 0;
    if (truth_action[part] == 1) {
      ++r.run_scored;
      r.run_right += ok ? 1 : 0;
    }
  }

  for (size_t k = 0; k < in.switches.size(); ++k) {
    const int sw = in.switches[k];
    const int end = k + 1 < in.switches.size() ? in.switches[k + 1] : n;
    int t = std::max(0, sw - 15);
    while (t < end && label[static_cast<size_t>(t)] != truth_action[k + 1]) ++t;
    r.label_lag.push_back(t - sw);
  }

  // Jerk over the switch windows, on the channels the offset may change.
  const std::vector<char>& mask = lib.actions[0].offsets[0].mask;
  const MotionMatrix uin = unwrap_rotations(in_f), uout = unwrap_rotations(out);
  const int half = static_cast<int>(std::lround(kJerkWindowS / m.frame_time_s));
  std::vector<char> in_window(static_cast<size_t>(n), 0);
  for (int sw : in.switches) {
    const int lo = std::max(0, sw - half), hi = std::min(n - 1, sw + half);
    for (int t = lo; t <= hi; ++t) in_window[static_cast<size_t>(t)] = 1;
    const double jo = jerk_rms(uout.middleRows(lo, hi - lo + 1), m.frame_time_s, mask);
    const double ji = jerk_rms(uin.middleRows(lo, hi - lo + 1), m.frame_time_s, mask);
    r.jerk_ratio.push_back(jo / ji);
  }
  // Context: the same ratio over the frames outside every window (third
  // differences only within runs of such frames), and the largest per-frame
  // change of the applied offset inside and outside the windows.
  double so = 0, si = 0;
  for (int t = 3; t < n; ++t) {
    bool outside = true;
    for (int k = 0; k <= 3; ++k) outside = outside && !in_window[static_cast<size_t>(t - k)];
    for (int c = 0; c < C; ++c) {
      if (!mask[static_cast<size_t>(c)]) continue;
      const double offset_step =
          (out.values(t, c) - in_f.values(t, c)) - (out.values(t - 1, c) - in_f.values(t - 1, c));
      // (The first second, where the offset fades in, is neither.)
      if (in_window[static_cast<size_t>(t)])
        r.window_step = std::max(r.window_step, std::fabs(offset_step));
      else if (t >= half)
        r.steady_step = std::max(r.steady_step, std::fabs(offset_step));
      if (!outside) continue;
      auto d3 = [&](const MotionMatrix& u) {
        return u(t, c) - 3 * u(t - 1, c) + 3 * u(t - 2, c) - u(t - 3, c);
      };
      so += d3(uout) * d3(uout);
      si += d3(uin) * d3(uin);
    }
  }
  r.steady_ratio = si > 0 ? std::sqrt(so / si) : 0;
  return r;
}

TEST_P(LiveSwitch, WalkRunWalkIsLabelledAndSmooth) {
  RESTYLE_REQUIRE_DATA(dir, "bandai-2");
  const std::string style = GetParam();
  const StyleLibrary lib = library(style);
  ASSERT_EQ(lib.actions[0].name, "walk");
  ASSERT_EQ(lib.actions[1].name, "run");
  const ActionModel& norm = lib.actions[0];
  const std::vector<int> truth = {0, 1, 0};  // walk, run, walk
  int scored = 0, right = 0, run_scored = 0, run_right = 0;
  double worst_jerk = 0;
  // Each test take: walk t, run t, walk of the next test take (even takes all
  // face the same way).
  const int takes[] = {2, 4, 6};
  for (int k = 0; k < 3; ++k) {
    const int t = takes[k], next = takes[(k + 1) % 3];
    Spliced s;
    append_part(s, load("walk", "normal", t), norm, 0, 0);
    // Walk -> run: cut the walk in its last 2.5 s, start the run in its first 0.4 s.
    append_part(s, load("run", "normal", t), norm, 75, 12);
    // Run -> walk: cut the run in its last 0.4 s, start the walk in its first 1.5 s.
    append_part(s, load("walk", "normal", next), norm, 12, 45);
    ASSERT_EQ(s.switches.size(), 2u);
    const Measured r = measure(lib, style, s, truth);
    scored += r.scored;
    right += r.right;
    run_scored += r.run_scored;
    run_right += r.run_right;
    std::printf(
        "[ switch  ] %-9s walk %d > run %d > walk %d (%d frames, switches at %d, %d): labels right "
        "%d/%d, new action labelled %+d, %+d frames from the switch; jerk ratio over +-1 s: %.3f, "
        "%.3f (away from switches %.3f); max offset step "
        "%.2f deg in the windows, %.2f away\n",
        style.c_str(), t, t, next, s.motion.frame_count(), s.switches[0], s.switches[1], r.right,
        r.scored, r.label_lag[0], r.label_lag[1], r.jerk_ratio[0], r.jerk_ratio[1], r.steady_ratio,
        r.window_step, r.steady_step);
    for (size_t w = 0; w < r.jerk_ratio.size(); ++w) {
      worst_jerk = std::max(worst_jerk, r.jerk_ratio[w]);
      EXPECT_LE(r.jerk_ratio[w], kJerkLimit)
          << style << ", take " << t << ", switch " << w << " at frame " << s.switches[w];
    }
  }
  const double share = static_cast<double>(right) / scored;
  const double run_share = static_cast<double>(run_right) / run_scored;
  std::printf(
      "[ switch  ] %-9s labels right on %d of %d frames (%.1f %%; run part %d of %d), worst jerk "
      "ratio %.3f\n",
      style.c_str(), right, scored, 100 * share, run_right, run_scored, worst_jerk);
  EXPECT_GE(share, kLabelShare) << style;
  // The walk parts are most of the frames; the run part must be labelled
  // right on its own too (a filter that never left walk would score ~93 %).
  EXPECT_GE(run_share, kLabelShare) << style;
}

INSTANTIATE_TEST_SUITE_P(Bandai, LiveSwitch,
                         ::testing::Values("active", "elderly", "exhausted", "feminine",
                                           "masculine", "youthful"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

}  // namespace
}  // namespace restyle
