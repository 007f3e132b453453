// SPDX-License-Identifier: MIT
// core/resample: time resampling on the short arc.
#include "restyle/core/resample.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "restyle/core/angles.hpp"
#include "restyle/core/synth.hpp"

namespace restyle {
namespace {

// One joint: Xposition, then three rotations.
Motion clip_of(int frames, double frame_time_s) {
  Motion m;
  Joint j;
  j.name = "Hips";
  j.channels = {Channel::kXposition, Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  m.skeleton.joints = {j};
  m.frame_time_s = frame_time_s;
  m.values = MotionMatrix::Zero(frames, 4);
  return m;
}

// Angles that cross ±180 both ways, sampled at 30 Hz and wrapped into
// [-180, 180) as a capture file holds them: Z rises 170 -> 230 (through
// +180 = -180), X falls -170 -> -230, Y stays near the wrap and wobbles
// across it every frame or two.
double z_true(double t) { return 170 + 40 * t; }
double x_true(double t) { return -170 - 40 * t; }
double y_true(double t) { return 180 + 6 * std::sin(9 * t); }

Motion crossing_clip() {
  Motion m = clip_of(46, 1.0 / 30);  // 1.5 s
  for (int i = 0; i < m.frame_count(); ++i) {
    const double t = i * m.frame_time_s;
    m.values(i, 0) = 10 * t;
    m.values(i, 1) = wrap_deg(z_true(t));
    m.values(i, 2) = wrap_deg(x_true(t));
    m.values(i, 3) = wrap_deg(y_true(t));
  }
  return m;
}

TEST(Resample, CrossingPlusMinus180NeverSwingsTheLongWay) {
  const Motion in = crossing_clip();
  const Motion out = resample(in, 1.0 / 20);
  ASSERT_EQ(out.frame_count(), 31);  // 1.5 s at 20 Hz, both ends included
  EXPECT_EQ(out.frame_time_s, 1.0 / 20);
  int straddles = 0;
  for (int k = 0; k < out.frame_count(); ++k) {
    const double t = k * out.frame_time_s;
    // Z and X are linear in time, so the short-arc interpolation is exact
    // (as an angle): the long way round would be off by up to 180 degrees.
    EXPECT_NEAR(wrap_deg(out.values(k, 1) - z_true(t)), 0.0, 1e-9) << "Z at frame " << k;
    EXPECT_NEAR(wrap_deg(out.values(k, 2) - x_true(t)), 0.0, 1e-9) << "X at frame " << k;
    EXPECT_NEAR(out.values(k, 0), 10 * t, 1e-9) << "position at frame " << k;
    // Every channel: the output lies on the short arc between its two input
    // neighbours, whichever side of the wrap they sit on.
    const double x = t * 30;
    const int i = static_cast<int>(std::floor(x + 1e-9));
    if (i + 1 >= in.frame_count()) continue;
    for (int c = 1; c < 4; ++c) {
      const double a = in.values(i, c), b = in.values(i + 1, c);
      const double arc = wrap_deg(b - a), along = wrap_deg(out.values(k, c) - a);
      EXPECT_LE(std::fabs(along), std::fabs(arc) + 1e-9) << "channel " << c << " frame " << k;
      if (along != 0) {
        EXPECT_EQ(along > 0, arc > 0) << "channel " << c << " frame " << k;
      }
      // And it never lands on the far side of the circle from both neighbours.
      EXPECT_LT(std::fabs(wrap_deg(out.values(k, c) - b)), std::fabs(arc) + 1e-9);
      if (std::fabs(b - a) > 180) ++straddles;
    }
  }
  // The test means something: neighbours on both sides of the wrap were
  // interpolated between (a naive lerp would have crossed 0 there).
  EXPECT_GE(straddles, 3);
}

TEST(Resample, OutputStaysOnTheEarlierNeighboursBranch) {
  Motion in = clip_of(2, 0.1);
  in.values(0, 1) = 178;
  in.values(1, 1) = -178;
  const Motion out = resample(in, 0.025);
  ASSERT_EQ(out.frame_count(), 5);
  EXPECT_DOUBLE_EQ(out.values(0, 1), 178);
  EXPECT_DOUBLE_EQ(out.values(1, 1), 179);
  EXPECT_DOUBLE_EQ(out.values(2, 1), 180);
  EXPECT_DOUBLE_EQ(out.values(3, 1), 181);
  EXPECT_DOUBLE_EQ(out.values(4, 1), -178);  // the last input frame, exactly
}

TEST(Resample, EqualRateIsABitIdenticalCopy) {
  SynthOptions o;
  o.duration_s = 2;
  o.fps = 20;
  const Motion in = synthesize_gait(o);
  const Motion out = resample(in, in.frame_time_s);
  ASSERT_EQ(out.frame_count(), in.frame_count());
  EXPECT_TRUE(out.values == in.values);
  EXPECT_EQ(out.skeleton.layout_id(), in.skeleton.layout_id());
}

TEST(Resample, InputFrameTimesKeepTheirValuesExactly) {
  SynthOptions o;
  o.duration_s = 2;
  o.fps = 30;
  const Motion in = synthesize_gait(o);
  const Motion out = resample(in, 1.0 / 20);
  ASSERT_EQ(in.frame_count(), 60);
  ASSERT_EQ(out.frame_count(), 40);  // 1.967 s: 0 .. 1.95 s
  // 20 Hz frame 2m is 30 Hz frame 3m.
  for (int m = 0; 2 * m < out.frame_count(); ++m)
    EXPECT_TRUE(out.values.row(2 * m) == in.values.row(3 * m)) << "frame " << 2 * m;
}

TEST(Resample, FrameCounts) {
  EXPECT_EQ(resampled_frame_count(61, 1.0 / 30, 1.0 / 20), 41);
  EXPECT_EQ(resampled_frame_count(61, 1.0 / 30, 1.0 / 30), 61);
  EXPECT_EQ(resampled_frame_count(60, 1.0 / 30, 1.0 / 20),
            40);  // 1.967 s: the last 20 Hz slot is at 1.95 s
  EXPECT_EQ(resampled_frame_count(1, 1.0 / 30, 1.0 / 20), 1);
  EXPECT_EQ(resampled_frame_count(0, 1.0 / 30, 1.0 / 20), 0);
  EXPECT_EQ(resampled_frame_count(3, 0.05, 0.01), 11);  // upsampling
}

TEST(Resample, RejectsFrameTimesThatAreNotPositive) {
  const Motion in = clip_of(3, 0.05);
  EXPECT_THROW(resample(in, 0), std::invalid_argument);
  EXPECT_THROW(resample(in, -0.05), std::invalid_argument);
  EXPECT_THROW(resample(in, std::nan("")), std::invalid_argument);
  EXPECT_THROW(resampled_frame_count(3, 0, 0.05), std::invalid_argument);
}

}  // namespace
}  // namespace restyle
