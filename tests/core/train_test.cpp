// SPDX-License-Identifier: MIT
// The method on the synthetic oracle: a style difference that is a function
// of gait phase alone, so Γ is known and a restyle can be checked frame by
// frame under changes of tempo and heading.
#include "restyle/core/train.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "restyle/core/angles.hpp"
#include "restyle/core/restyle.hpp"
#include "restyle/core/score.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/core/warp.hpp"

namespace restyle {
namespace {

Motion make(const std::string& action, const std::string& style, double heading, double tempo,
            double phase, double duration = 8.0) {
  SynthOptions o;
  o.action = action;
  o.style = style_preset(style);
  o.style.tempo *= tempo;
  o.heading_deg = heading;
  o.start_phase = phase;
  o.duration_s = duration;
  return synthesize_gait(o);
}

// The tempo multiplier that gives `style` the cycle of a normal walker at `tempo`.
double same_cadence(const std::string& action, const std::string& style, double tempo) {
  return tempo * synth_cycle_s(action, style_preset(style)) /
         synth_cycle_s(action, style_preset("normal"));
}

struct Trained {
  ActionModel model;
};

Trained train(const std::string& action, const std::string& to) {
  const Motion b1 = make(action, "normal", 0, 1.0, 0.1),
               b2 = make(action, "normal", 180, 1.05, 0.4);
  const Motion t1 = make(action, to, 0, 1.0, 0.2), t2 = make(action, to, 180, 0.95, 0.7);
  TrainOptions o;
  Trained t;
  t.model = build_action_model(action, "normal", {&b1, &b2}, o);
  t.model.offsets.push_back(train_offset(t.model, {&b1, &b2}, {&t1, &t2}, to, o));
  return t;
}

// RMS over masked channels of frames inside the cycled span (the first and
// last step fade by design), wrapped differences.
double masked_rms(const Motion& a, const Motion& b, const std::vector<char>& mask, int skip) {
  double s = 0;
  int n = 0;
  for (int t = skip; t < a.frame_count() - skip; ++t)
    for (int c = 0; c < a.channel_count(); ++c)
      if (mask[static_cast<size_t>(c)]) {
        const double d = wrap_deg(a.values(t, c) - b.values(t, c));
        s += d * d;
        ++n;
      }
  return std::sqrt(s / n);
}

TEST(StyleOracle, RestyledWalkMatchesTheTargetUnderTempoAndHeading) {
  const Trained t = train("walk", "elderly");
  const StyleOffset& off = t.model.offsets.front();
  for (double tempo : {0.8, 1.2}) {
    for (double heading : {0.0, 180.0}) {
      const Motion in = make("walk", "normal", heading, tempo, 0.3);
      // The target style at the input's own cadence, so that frame t of
      // both is at the same gait phase.
      const Motion truth =
          make("walk", "elderly", heading, same_cadence("walk", "elderly", tempo), 0.3);
      ASSERT_EQ(in.frame_count(), truth.frame_count());
      const Motion out = restyle_offline(t.model, in, {{"elderly", 1.0}}, {});
      const int skip = static_cast<int>(std::ceil(t.model.step_mean_s * in.fps() / tempo)) + 2;
      const double before = masked_rms(in, truth, off.mask, skip);
      const double after = masked_rms(out, truth, off.mask, skip);
      std::printf("oracle walk tempo %.1f heading %3.0f: rms to truth %.3f deg (untouched %.3f)\n",
                  tempo, heading, after, before);
      EXPECT_LT(after, 1.0) << "tempo " << tempo << " heading " << heading
                            << " (untouched: " << before << ")";
      EXPECT_GT(before, 3.0);  // the oracle is not trivial
    }
  }
}

TEST(StyleOracle, RootTranslationAndHeadingJointsNeverChange) {
  const Trained t = train("walk", "active");
  const Motion in = make("walk", "normal", 180, 1.1, 0.0);
  const Motion out = restyle_offline(t.model, in, {{"active", 1.7}}, {});
  ASSERT_EQ(out.values.rows(), in.values.rows());
  // Joints 0 (root) and 1 (Hips) carry position and heading.
  const Skeleton& s = in.skeleton;
  const int end = s.joints[1].first_channel + static_cast<int>(s.joints[1].channels.size());
  EXPECT_EQ((out.values.leftCols(end) - in.values.leftCols(end)).cwiseAbs().maxCoeff(), 0.0);
  // Position channels of every joint stay.
  for (int c = 0; c < s.channel_count(); ++c) {
    if (!is_rotation(s.channel_at(c))) {
      EXPECT_EQ((out.values.col(c) - in.values.col(c)).cwiseAbs().maxCoeff(), 0.0);
    }
  }
  EXPECT_EQ(out.skeleton.layout_id(), in.skeleton.layout_id());
  EXPECT_EQ(out.frame_time_s, in.frame_time_s);
}

TEST(StyleOracle, NoSeamAtCycleJoinsOrClipEnds) {
  const Trained t = train("run", "active");
  const Motion in = make("run", "normal", 0, 1.0, 0.55, 4.0);
  const Motion out = restyle_offline(t.model, in, {{"active", 1.0}}, {});
  // The third difference of the offset alone stays small everywhere: a
  // step where one cycle meets the next, or an offset switched on at the
  // first boundary, would show as a spike.
  const MotionMatrix d = out.values - in.values;
  double worst = 0, typical = 0;
  int n = 0;
  for (int r = 3; r < d.rows(); ++r) {
    const double j =
        (d.row(r) - 3 * d.row(r - 1) + 3 * d.row(r - 2) - d.row(r - 3)).cwiseAbs().maxCoeff();
    worst = std::max(worst, j);
    typical += j;
    ++n;
  }
  typical /= n;
  EXPECT_LT(worst, 6 * typical) << "worst " << worst << " typical " << typical;
  const std::vector<char> all(static_cast<size_t>(in.channel_count()), 1);
  EXPECT_LT(jerk_rms(out.values, out.frame_time_s, all),
            1.1 * jerk_rms(in.values, in.frame_time_s, all) + jerk_rms(d, in.frame_time_s, all));
}

TEST(StyleOracle, WeightScalesAndStylesAddAsAWeightedSum) {
  Trained t = train("walk", "elderly");
  const Trained a = train("walk", "active");
  t.model.offsets.push_back(a.model.offsets.front());
  const Motion in = make("walk", "normal", 0, 1.0, 0.0);
  const Motion one = restyle_offline(t.model, in, {{"elderly", 1.0}}, {});
  const Motion neg = restyle_offline(t.model, in, {{"elderly", -0.5}}, {});
  const Motion act = restyle_offline(t.model, in, {{"active", 1.0}}, {});
  const Motion mix = restyle_offline(t.model, in, {{"elderly", 0.5}, {"active", 2.0}}, {});
  const MotionMatrix d1 = one.values - in.values, dn = neg.values - in.values;
  const MotionMatrix da = act.values - in.values, dm = mix.values - in.values;
  EXPECT_LT((dn + 0.5 * d1).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((dm - 0.5 * d1 - 2.0 * da).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_GT(d1.cwiseAbs().maxCoeff(), 1.0);
}

// The report's largest offset is what the whole mix changed: a style given
// twice doubles it (it reported the largest of one style alone).
TEST(StyleOracle, TheReportedLargestOffsetIsTheMixs) {
  Trained t = train("walk", "elderly");
  const Trained a = train("walk", "active");
  t.model.offsets.push_back(a.model.offsets.front());
  const Motion in = make("walk", "normal", 0, 1.0, 0.0);
  for (const std::vector<StyleWeight>& mix :
       std::vector<std::vector<StyleWeight>>{{{"elderly", 1.0}},
                                             {{"elderly", 1.0}, {"elderly", 1.0}},
                                             {{"elderly", 0.5}, {"active", 0.5}}}) {
    ApplyReport rep;
    const Motion out = restyle_offline(t.model, in, mix, {}, &rep);
    EXPECT_DOUBLE_EQ(rep.max_offset_deg, (out.values - in.values).cwiseAbs().maxCoeff())
        << mix.size() << " styles, " << mix.back().style;
  }
  ApplyReport one, twice;
  (void)restyle_offline(t.model, in, {{"elderly", 1.0}}, {}, &one);
  (void)restyle_offline(t.model, in, {{"elderly", 1.0}, {"elderly", 1.0}}, {}, &twice);
  EXPECT_GT(one.max_offset_deg, 1.0);
  EXPECT_NEAR(twice.max_offset_deg, 2 * one.max_offset_deg, 1e-9);
}

TEST(StyleOracle, UnknownStyleNamesTheKnownOnes) {
  const Trained t = train("walk", "elderly");
  const Motion in = make("walk", "normal", 0, 1.0, 0.0);
  try {
    restyle_offline(t.model, in, {{"zombie", 1.0}}, {});
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("elderly"), std::string::npos) << e.what();
  }
}

TEST(StyleOracle, InterpolationBaselineAtFullWeightGivesTheTargetCycle) {
  const Trained t = train("walk", "elderly");
  const Motion in = make("walk", "normal", 0, 1.0, 0.3);
  const Motion truth = make("walk", "elderly", 0, same_cadence("walk", "elderly", 1.0), 0.3);
  ApplyOptions o;
  o.method = Method::kInterpolate;
  const Motion out = restyle_offline(t.model, in, {{"elderly", 1.0}}, o);
  const int skip = static_cast<int>(t.model.step_mean_s * in.fps()) + 2;
  EXPECT_LT(masked_rms(out, truth, t.model.offsets.front().mask, skip), 1.5);
}

TEST(PeriodicLowpass, KeepsLowHarmonicsAndRemovesHighOnes) {
  MotionMatrix c(64, 2);
  for (int r = 0; r < 64; ++r) {
    const double p = 2 * 3.14159265358979323846 * r / 64;
    c(r, 0) = 3 + 2 * std::cos(p) + std::sin(2 * p);
    c(r, 1) = std::cos(20 * p);
  }
  const MotionMatrix f = periodic_lowpass(c, 8.0);
  // Harmonic 2 passes with gain 1/sqrt(1 + (2/8)^8); harmonic 20 keeps
  // 1/sqrt(1 + 2.5^8) = 0.0256 of its amplitude.
  EXPECT_LT((f.col(0) - c.col(0)).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_NEAR(f.col(1).cwiseAbs().maxCoeff(), 1 / std::sqrt(1 + std::pow(2.5, 8)), 1e-9);
  // Zero phase: a symmetric input stays symmetric about sample 0.
  for (int r = 1; r < 32; ++r) EXPECT_NEAR(f(r, 1), f(64 - r, 1), 1e-12);
}

TEST(Warp, StepsLandOnTheCanonicalTimeline) {
  MotionMatrix a(30, 1);
  for (int t = 0; t < 30; ++t) a(t, 0) = t;
  Cycle c;
  c.bounds = {2, 10, 26};
  const MotionMatrix w = warp_cycle(a, c, 4);
  ASSERT_EQ(w.rows(), 8);
  const double expect[] = {2, 4, 6, 8, 10, 14, 18, 22};
  for (int i = 0; i < 8; ++i) EXPECT_DOUBLE_EQ(w(i, 0), expect[i]);
}

TEST(Warp, PhaseIsContinuousAcrossBoundariesAndExtrapolatesAtTheEnds) {
  LabelledBoundaries b;
  b.frames = {5, 15, 27, 37};
  b.parity = {1, 0, 1, 0};
  std::vector<double> phase;
  std::vector<char> inside;
  phase_of_frames(b, 45, 2, 32, 10.0, phase, inside);
  EXPECT_DOUBLE_EQ(phase[5], 32.0);
  EXPECT_DOUBLE_EQ(phase[15], 0.0);
  EXPECT_DOUBLE_EQ(phase[21], 16.0);
  EXPECT_DOUBLE_EQ(phase[27], 32.0);
  EXPECT_NEAR(phase[0], 32.0 - 16.0, 1e-12);  // 5 frames before at 3.2 samples a frame
  EXPECT_NEAR(phase[40], 3 * 3.2, 1e-12);
  EXPECT_FALSE(inside[0]);
  EXPECT_TRUE(inside[20]);
  EXPECT_FALSE(inside[44]);
}

TEST(Mask, DefaultKeepsHeadingJointsOutAndNamesAreChecked) {
  const Skeleton s = bandai_like_skeleton();
  const std::vector<char> m = default_mask(s);
  const std::vector<char> p = default_mask(s, false);
  const int head = s.find_joint("Head"), hips = s.find_joint("Hips"),
            leg = s.find_joint("UpperLeg_R");
  const auto rot = [&](int j, const std::vector<char>& mask) {
    return mask[static_cast<size_t>(s.joints[static_cast<size_t>(j)].first_channel + 3)];
  };
  EXPECT_TRUE(rot(head, m));
  EXPECT_FALSE(rot(head, p));
  EXPECT_FALSE(rot(hips, m));
  EXPECT_TRUE(rot(leg, m));
  EXPECT_FALSE(
      m[static_cast<size_t>(s.joints[static_cast<size_t>(leg)].first_channel)]);  // position
  EXPECT_THROW(mask_from_joints(s, {"Tail"}), std::invalid_argument);
  EXPECT_THROW(mask_from_joints(s, {"Hips"}), std::invalid_argument);
}

}  // namespace
}  // namespace restyle
