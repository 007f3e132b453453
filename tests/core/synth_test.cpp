// SPDX-License-Identifier: MIT
#include "restyle/core/synth.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "restyle/core/angles.hpp"
#include "restyle/core/kinematics.hpp"

namespace restyle {
namespace {

constexpr int kHips = 1;

// Rotation columns of every joint below Hips: the channels the oracle
// properties are stated on.
std::vector<int> body_rotation_columns(const Skeleton& s) {
  std::vector<int> out;
  for (int c : rotation_columns(s))
    if (s.joint_of_channel(c) > kHips) out.push_back(c);
  return out;
}

SynthOptions walk_options(const std::string& style, double tempo, double heading_deg) {
  SynthOptions o;
  o.style = style_preset(style);
  o.style.tempo = tempo;
  o.heading_deg = heading_deg;
  return o;
}

// Phase distance to the nearest strike (multiple of 0.5), in cycles.
double distance_to_strike(double phase) {
  const double half = phase * 2.0;
  return std::abs(half - std::round(half)) / 2.0;
}

TEST(SynthGait, IsDeterministic) {
  SynthOptions o;
  o.noise_deg = 1.5;
  o.seed = 42;
  o.heading_deg = 33;
  const Motion a = synthesize_gait(o);
  const Motion b = synthesize_gait(o);
  ASSERT_EQ(a.values.rows(), b.values.rows());
  EXPECT_TRUE((a.values.array() == b.values.array()).all());
  o.seed = 43;
  const Motion c = synthesize_gait(o);
  EXPECT_GT((a.values - c.values).cwiseAbs().maxCoeff(), 0.1) << "the seed must matter";
}

TEST(SynthGait, HasTheBandaiLayoutAndFrameCount) {
  const char* names[] = {"joint_Root", "Hips",       "Spine",      "Chest",      "Neck",
                         "Head",       "Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L",
                         "Shoulder_R", "UpperArm_R", "LowerArm_R", "Hand_R",     "UpperLeg_L",
                         "LowerLeg_L", "Foot_L",     "Toes_L",     "UpperLeg_R", "LowerLeg_R",
                         "Foot_R",     "Toes_R"};
  const int parents[] = {-1, 0,  1,  2, 3,  4,  3,  6, 7,  8,  3,
                         10, 11, 12, 1, 14, 15, 16, 1, 18, 19, 20};
  const Skeleton s = bandai_like_skeleton();
  ASSERT_EQ(s.joints.size(), 22u);
  EXPECT_EQ(s.channel_count(), 132);
  EXPECT_EQ(s.up_axis, 1);
  EXPECT_EQ(s.length_unit, "cm");
  const std::vector<Channel> order = {Channel::kXposition, Channel::kYposition,
                                      Channel::kZposition, Channel::kZrotation,
                                      Channel::kXrotation, Channel::kYrotation};
  for (size_t j = 0; j < s.joints.size(); ++j) {
    EXPECT_EQ(s.joints[j].name, names[j]);
    EXPECT_EQ(s.joints[j].parent, parents[j]) << names[j];
    EXPECT_EQ(s.joints[j].channels, order) << names[j];
    EXPECT_EQ(s.joints[j].first_channel, static_cast<int>(6 * j));
    const std::string n = names[j];
    const bool leaf = n == "Head" || n.rfind("Hand", 0) == 0 || n.rfind("Toes", 0) == 0;
    EXPECT_EQ(s.joints[j].has_end_site, leaf) << n;
  }
  EXPECT_NEAR(s.joints[15].offset.x(), 39.08, 1e-9);  // LowerLeg_L: thigh length
  EXPECT_NEAR(s.joints[19].offset.x(), -39.08, 1e-9);

  for (double duration : {10.0, 2.51, 0.0}) {
    for (double fps : {30.0, 20.0, 120.0}) {
      SynthOptions o;
      o.duration_s = duration;
      o.fps = fps;
      const Motion m = synthesize_gait(o);
      EXPECT_EQ(m.frame_count(), static_cast<int>(std::llround(duration * fps)));
      EXPECT_EQ(m.channel_count(), 132);
      EXPECT_DOUBLE_EQ(m.frame_time_s, 1.0 / fps);
      EXPECT_EQ(m.skeleton.layout_id(), s.layout_id());
    }
  }
  // joint_Root all zero; positions below Hips equal the offsets, as in Bandai.
  const Motion m = synthesize_gait(SynthOptions{});
  EXPECT_EQ(m.values.leftCols(6).cwiseAbs().maxCoeff(), 0.0);
  for (int j = 2; j < 22; ++j)
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(m.values.col(6 * j + k).maxCoeff(), s.joints[j].offset[k]);
}

TEST(SynthGait, WalkAndRunCyclesLastThirtyTwoAndTwentyTwoFrames) {
  EXPECT_NEAR(synth_cycle_s("walk", GaitStyle{}) * 30, 32.0, 1e-9);
  EXPECT_NEAR(synth_cycle_s("run", GaitStyle{}) * 30, 22.0, 1e-9);
  GaitStyle fast;
  fast.tempo = 1.25;
  EXPECT_NEAR(synth_cycle_s("walk", fast), kWalkCycleS / 1.25, 1e-12);
  SynthOptions o;
  o.start_phase = 0.25;
  EXPECT_NEAR(synth_phase(o, 0), 0.25, 1e-12);
  EXPECT_NEAR(synth_phase(o, 32), 1.25, 1e-12);
}

// Property (a): B - A on every rotation channel below Hips depends on phase
// only. Frames are compared where every tempo lands on the same phase: with
// 32 frames per cycle at tempo 1, tempo 0.8 repeats a phase every 40 frames
// and tempo 1.2 every 80 frames (3 cycles).
TEST(SynthGait, StyleDifferenceIsAFunctionOfPhaseAlone) {
  const Skeleton s = bandai_like_skeleton();
  const std::vector<int> cols = body_rotation_columns(s);
  const int samples = 16;
  const MotionMatrix truth =
      synth_style_offset("walk", style_preset("normal"), style_preset("elderly"), samples);
  const struct {
    double tempo;
    int frames_per_repeat;
  } tempi[] = {{1.0, 32}, {0.8, 40}, {1.2, 80}};
  int compared = 0;
  for (int k = 0; k < samples; ++k) {
    const double phase = static_cast<double>(k) / samples;
    for (const auto& t : tempi) {
      for (double heading : {0.0, 180.0}) {
        SynthOptions a = walk_options("normal", t.tempo, heading);
        SynthOptions b = walk_options("elderly", t.tempo, heading);
        a.start_phase = b.start_phase = phase;
        a.duration_s = b.duration_s = 6;
        const Motion ma = synthesize_gait(a);
        const Motion mb = synthesize_gait(b);
        for (int i = 0; i < ma.frame_count(); i += t.frames_per_repeat) {
          for (int c : cols) {
            const double d = wrap_deg(mb.values(i, c) - ma.values(i, c));
            ASSERT_NEAR(d, truth(k, c), 1e-6)
                << "phase " << phase << " tempo " << t.tempo << " heading " << heading << " frame "
                << i << " " << s.channel_names()[c];
            ++compared;
          }
        }
      }
    }
  }
  EXPECT_GT(compared, 10000);
  // The offset is not trivially zero, and normal -> normal is.
  EXPECT_GT(truth.cwiseAbs().maxCoeff(), 5.0);
  EXPECT_EQ(synth_style_offset("walk", GaitStyle{}, GaitStyle{}, 8).cwiseAbs().maxCoeff(), 0.0);
}

// Property (b): the summed angular speed of the channels below Hips has its
// local minima at the strikes, raw and with every channel normalised (as the
// segmenter's Φ does), for every preset of both actions.
TEST(SynthGait, SummedAngularSpeedIsLowestAtTheStrikes) {
  for (const char* action : {"walk", "run"}) {
    for (const std::string& style : style_preset_names()) {
      SynthOptions o;
      o.action = action;
      o.style = style_preset(style);
      o.start_phase = 0.1;  // minima fall between frames, not on them
      const Motion m = synthesize_gait(o);
      const std::vector<int> cols = body_rotation_columns(m.skeleton);
      const double cycles_per_frame = synth_phase(o, 1) - synth_phase(o, 0);
      for (bool normalise : {false, true}) {
        // speed[i] lies between frames i and i + 1.
        std::vector<double> speed(static_cast<size_t>(m.frame_count() - 1), 0.0);
        for (int c : cols) {
          const Eigen::VectorXd x = m.values.col(c);
          const double sd = std::sqrt((x.array() - x.mean()).square().mean());
          const double w = normalise ? 1.0 / (sd + 1e-6) : 1.0;
          for (size_t i = 0; i + 1 < static_cast<size_t>(x.size()); ++i)
            speed[i] += w * std::abs(x[i + 1] - x[i]);
        }
        int minima = 0;
        for (size_t i = 1; i + 1 < speed.size(); ++i) {
          if (speed[i] <= speed[i - 1] && speed[i] <= speed[i + 1]) {
            const double phase = synth_phase(o, static_cast<int>(i)) + 0.5 * cycles_per_frame;
            EXPECT_LE(distance_to_strike(phase), cycles_per_frame)
                << action << " " << style << (normalise ? " normalised" : "") << " frame " << i;
            ++minima;
          }
        }
        const double steps = 2.0 * (synth_phase(o, m.frame_count() - 1) - o.start_phase);
        EXPECT_GE(minima, static_cast<int>(steps) - 1) << action << " " << style;
        EXPECT_LE(minima, static_cast<int>(steps) + 1) << action << " " << style;
      }
    }
  }
}

// Property (c): the right limbs are the left ones half a cycle later, and the
// two strike poses differ, so a boundary's parity can be told.
TEST(SynthGait, RightLimbsRepeatTheLeftHalfACycleLater) {
  const char* limbs[] = {"Shoulder", "UpperArm", "LowerArm", "Hand",
                         "UpperLeg", "LowerLeg", "Foot",     "Toes"};
  for (const char* style : {"normal", "elderly", "feminine"}) {
    SynthOptions o = walk_options(style, 1.0, 0.0);  // 32 frames per cycle
    const Motion m = synthesize_gait(o);
    const Skeleton& s = m.skeleton;
    for (const char* limb : limbs) {
      const int l = s.find_joint(std::string(limb) + "_L");
      const int r = s.find_joint(std::string(limb) + "_R");
      for (int k = 3; k < 6; ++k) {
        const int cl = s.joints[l].first_channel + k, cr = s.joints[r].first_channel + k;
        const double mean_l = m.values.col(cl).head(32).mean();
        const double mean_r = m.values.col(cr).head(32).mean();
        for (int i = 0; i < 64; ++i)
          ASSERT_NEAR(m.values(i, cl) - mean_l, m.values(i + 16, cr) - mean_r, 1e-9)
              << style << " " << limb << " channel " << k << " frame " << i;
      }
    }
    // Left thigh forward at phase 0, back at 0.5 (Y > 0 swings it backwards).
    const int thigh_y = s.joints[s.find_joint("UpperLeg_L")].first_channel + 5;
    EXPECT_GT(m.values(16, thigh_y) - m.values(0, thigh_y), 10.0) << style;
    const std::vector<int> cols = body_rotation_columns(s);
    double diff = 0;
    for (int c : cols) diff = std::max(diff, std::abs(m.values(16, c) - m.values(0, c)));
    EXPECT_GT(diff, 10.0) << style;
  }
}

// Property (d): only Hips knows the heading, and its global rotation is the
// heading-0 one turned about the up axis.
TEST(SynthGait, HeadingOnlyTurnsTheHips) {
  const Skeleton s = bandai_like_skeleton();
  const std::vector<int> cols = body_rotation_columns(s);
  SynthOptions o0 = walk_options("exhausted", 0.9, 0.0);
  const Motion m0 = synthesize_gait(o0);
  for (double heading : {180.0, 90.0, -135.0, 30.0}) {
    SynthOptions oh = o0;
    oh.heading_deg = heading;
    const Motion mh = synthesize_gait(oh);
    const Eigen::Matrix3d up = rotation_about(1, heading);
    for (int i = 0; i < m0.frame_count(); ++i) {
      for (int c : cols) ASSERT_EQ(mh.values(i, c), m0.values(i, c)) << heading << " frame " << i;
      const Pose p0 = forward_kinematics(s, m0.values.row(i).data());
      const Pose ph = forward_kinematics(s, mh.values.row(i).data());
      ASSERT_NEAR((ph.rotation[kHips] - up * p0.rotation[kHips]).norm(), 0.0, 1e-9) << heading;
      ASSERT_NEAR((ph.position[kHips] - up * p0.position[kHips]).norm(), 0.0, 1e-9) << heading;
      if (i > 0) {
        // Continuous Euler series (away from the ±90 gimbal lock the steps
        // stay small; at 90 they are still never a 360 jump).
        for (int k = 9; k < 12; ++k)
          ASSERT_LT(std::abs(mh.values(i, k) - mh.values(i - 1, k)), 90.0) << heading;
      }
    }
  }
  // Bandai's branches: facing +Z Hips Z is near +90, facing -Z near -90.
  SynthOptions o180 = o0;
  o180.heading_deg = 180;
  const Motion m180 = synthesize_gait(o180);
  EXPECT_NEAR(m0.values(0, 9), 90.0, 10.0);
  EXPECT_NEAR(m180.values(0, 9), -90.0, 10.0);
  EXPECT_NEAR(m0.values(0, 10), 0.0, 15.0);
  EXPECT_NEAR(m180.values(0, 10), 0.0, 15.0);
}

TEST(SynthGait, HipsProgressAlongTheHeadingAtStrideTimesTempo) {
  for (double heading : {0.0, 90.0, 180.0}) {
    SynthOptions o;
    o.heading_deg = heading;
    o.style.stride = 0.9;
    o.style.tempo = 0.8;  // 40 frames per cycle
    o.duration_s = 4;
    const Motion m = synthesize_gait(o);
    const int cycle = static_cast<int>(std::lround(synth_cycle_s(o.action, o.style) * o.fps));
    ASSERT_NEAR(cycle / o.fps, synth_cycle_s(o.action, o.style), 1e-9);
    const Eigen::Vector3d start = m.values.row(0).segment<3>(6).transpose();
    const Eigen::Vector3d after = m.values.row(cycle).segment<3>(6).transpose();
    const Eigen::Vector3d forward = rotation_about(1, heading) * Eigen::Vector3d::UnitZ();
    // One cycle covers 0.9 of the 117 cm normal cycle (the lateral sway and
    // the bob are back where they were).
    EXPECT_NEAR((after - start).dot(forward), 0.9 * 117.0, 1e-6) << heading;
    EXPECT_NEAR((after - start).norm(), 0.9 * 117.0, 1e-6) << heading;
    const double speed_cm_s = 0.9 * 117.0 / synth_cycle_s(o.action, o.style);
    EXPECT_NEAR(speed_cm_s, 0.9 * 0.8 * 117.0 / kWalkCycleS, 1e-9);
  }
}

// The figure stands and walks: head over hips, feet on the ground and below
// the knees, hands below the shoulders, in every frame of every preset.
TEST(SynthGait, PosesArePlausible) {
  for (const char* action : {"walk", "run"}) {
    for (const std::string& style : style_preset_names()) {
      for (double heading : {0.0, 180.0}) {
        SynthOptions o;
        o.action = action;
        o.style = style_preset(style);
        o.heading_deg = heading;
        o.duration_s = 3;
        const Motion m = synthesize_gait(o);
        const Skeleton& s = m.skeleton;
        auto at = [&](const Pose& p, const std::string& n) { return p.position[s.find_joint(n)]; };
        for (int i = 0; i < m.frame_count(); ++i) {
          const Pose p = forward_kinematics(s, m.values.row(i).data());
          const std::string what =
              std::string(action) + " " + style + " frame " + std::to_string(i);
          EXPECT_GT(at(p, "Head").y() - at(p, "Hips").y(), 35.0) << what;
          const Eigen::Vector3d head_offset = at(p, "Head") - at(p, "Hips");
          EXPECT_LT(std::hypot(head_offset.x(), head_offset.z()), 20.0) << what;
          double lowest = 1e9;
          for (const char* side : {"_L", "_R"}) {
            const std::string sd = side;
            const double knee = at(p, "LowerLeg" + sd).y();
            for (const char* f : {"Foot", "Toes"}) {
              const double y = at(p, f + sd).y();
              EXPECT_LT(y, knee - 5.0) << what << " " << f << sd;
              EXPECT_LT(y, 30.0) << what << " " << f << sd;
              lowest = std::min(lowest, y);
            }
            EXPECT_LT(at(p, "Hand" + sd).y(), at(p, "Shoulder" + sd).y() - 2.0) << what;
            EXPECT_LT(knee, at(p, "Hips").y() - 20.0) << what;
          }
          EXPECT_GT(lowest, 0.0) << what;
          EXPECT_LT(lowest, 8.0) << what;
        }
      }
    }
  }
}

TEST(SynthGait, NoiseIsSmoothAndSeeded) {
  SynthOptions clean;
  SynthOptions noisy = clean;
  noisy.noise_deg = 2.0;
  noisy.seed = 7;
  const Motion a = synthesize_gait(clean);
  const Motion b = synthesize_gait(noisy);
  const std::vector<int> cols = body_rotation_columns(a.skeleton);
  double sum_sq = 0, max_step = 0;
  int n = 0;
  for (int c : cols) {
    for (int i = 0; i < a.frame_count(); ++i) {
      const double d = b.values(i, c) - a.values(i, c);
      sum_sq += d * d;
      ++n;
      if (i > 0)
        max_step = std::max(max_step, std::abs(d - (b.values(i - 1, c) - a.values(i - 1, c))));
    }
  }
  const double rms = std::sqrt(sum_sq / n);
  EXPECT_GT(rms, 1.0);
  EXPECT_LT(rms, 3.0);
  // Three sines under 1.5 Hz of amplitude 1.63 move at most ~1.5 degrees a frame at 30 fps.
  EXPECT_LT(max_step, 1.6);
}

TEST(SynthGait, UnknownPresetNamesTheKnownOnes) {
  const std::vector<std::string> names = style_preset_names();
  for (const char* required : {"normal", "elderly", "active", "exhausted", "feminine"})
    EXPECT_NE(std::find(names.begin(), names.end(), required), names.end()) << required;
  for (const std::string& n : names) EXPECT_NO_THROW(style_preset(n));
  EXPECT_EQ(style_preset("normal").tempo, 1.0);
  try {
    style_preset("sneaky");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("sneaky"), std::string::npos) << msg;
    for (const std::string& n : names) EXPECT_NE(msg.find(n), std::string::npos) << msg;
  }
}

TEST(SynthGait, RejectsBadOptions) {
  SynthOptions o;
  o.action = "swim";
  EXPECT_THROW(synthesize_gait(o), std::invalid_argument);
  o = SynthOptions{};
  o.fps = 0;
  EXPECT_THROW(synthesize_gait(o), std::invalid_argument);
  o = SynthOptions{};
  o.style.tempo = 0;
  EXPECT_THROW(synthesize_gait(o), std::invalid_argument);
  o = SynthOptions{};
  o.duration_s = -1;
  EXPECT_THROW(synthesize_gait(o), std::invalid_argument);
  o = SynthOptions{};
  o.noise_deg = -1;
  EXPECT_THROW(synthesize_gait(o), std::invalid_argument);
  o = SynthOptions{};
  o.heading_deg = std::nan("");
  EXPECT_THROW(synthesize_gait(o), std::invalid_argument);
  EXPECT_THROW(synth_style_offset("walk", GaitStyle{}, GaitStyle{}, 0), std::invalid_argument);
}

}  // namespace
}  // namespace restyle
