// SPDX-License-Identifier: MIT
// The acceptance protocol on the real Bandai takes (skipped when absent):
// train normal -> style on takes 1, 3, 5; restyle normal takes 2, 4, 6; score
// against the style take of the same number, style take 1 the other take.
#include "restyle/tools/eval.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "support/test_support.hpp"

namespace restyle::tools {
namespace {

struct Summary {
  double gap_median, gap_min, jerk_median;
  int undefined;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

Summary summarise(const std::vector<EvalCase>& cases, const std::string& action) {
  std::vector<double> g, j;
  int undefined = 0;
  for (const EvalCase& c : cases) {
    if (c.action != action) continue;
    EXPECT_TRUE(c.ok) << c.action << " " << c.style << " " << c.test_take << ": " << c.error;
    if (!c.ok) continue;
    // Root translation of every output equals the input's, frame for frame.
    EXPECT_TRUE(c.score.has_root_translation_change);
    EXPECT_EQ(c.score.root_translation_change, 0.0) << c.style << " " << c.test_take;
    EXPECT_EQ(c.score.frames_output, c.score.frames_input);
    if (c.score.gap_defined)
      g.push_back(c.score.gap_closed);
    else
      ++undefined;
    j.push_back(c.score.jerk_ratio);
  }
  EXPECT_EQ(g.size() + static_cast<size_t>(undefined), 18u);
  return {median(g), *std::min_element(g.begin(), g.end()), median(j), undefined};
}

std::vector<EvalCase> run(bool live, const std::string& data) {
  EvalConfig c;
  c.data_dir = data;
  c.live = live;
  return run_eval(c, {});
}

TEST(BandaiProtocol, OfflineMeetsTheTargets) {
  RESTYLE_REQUIRE_DATA(data, "bandai-2");
  const auto cases = run(false, data);
  const Summary walk = summarise(cases, "walk"), runs = summarise(cases, "run");
  std::printf("offline walk: median %.3f min %.3f jerk %.3f; run: median %.3f min %.3f jerk %.3f\n",
              walk.gap_median, walk.gap_min, walk.jerk_median, runs.gap_median, runs.gap_min,
              runs.jerk_median);
  EXPECT_GE(walk.gap_median, 0.97);
  EXPECT_GE(walk.gap_min, 0.80);
  EXPECT_GE(runs.gap_median, 0.88);
  EXPECT_GE(runs.gap_min, 0.50);
  EXPECT_LE(walk.jerk_median, 1.10);
  EXPECT_LE(runs.jerk_median, 1.10);
}

TEST(BandaiProtocol, LiveMeetsTheTargets) {
  RESTYLE_REQUIRE_DATA(data, "bandai-2");
  const auto cases = run(true, data);
  const Summary walk = summarise(cases, "walk"), runs = summarise(cases, "run");
  std::printf("live walk: median %.3f min %.3f jerk %.3f; run: median %.3f min %.3f jerk %.3f\n",
              walk.gap_median, walk.gap_min, walk.jerk_median, runs.gap_median, runs.gap_min,
              runs.jerk_median);
  EXPECT_GE(walk.gap_median, 0.97);
  EXPECT_GE(walk.gap_min, 0.75);
  EXPECT_GE(runs.gap_median, 0.85);
  EXPECT_GE(runs.gap_min, 0.50);
  EXPECT_LE(walk.jerk_median, 1.10);
  EXPECT_LE(runs.jerk_median, 1.10);
}

}  // namespace
}  // namespace restyle::tools
