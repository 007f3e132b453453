// SPDX-License-Identifier: MIT
#include "restyle/core/score.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "restyle/core/angles.hpp"
#include "restyle/io/bvh.hpp"
#include "support/test_support.hpp"

namespace restyle {
namespace {

constexpr double kPi = 3.14159265358979323846;

Joint make_joint(const std::string& name, int parent, Eigen::Vector3d offset, int first,
                 bool position) {
  Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = offset;
  j.first_channel = first;
  if (position) j.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition};
  for (Channel c : {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation})
    j.channels.push_back(c);
  return j;
}

// Root (position + rotation), Hips, then two legs ending in toes and a spine.
Skeleton walker_skeleton() {
  Skeleton s;
  int c = 0;
  auto add = [&](const std::string& name, int parent, Eigen::Vector3d off, bool pos = false) {
    s.joints.push_back(make_joint(name, parent, off, c, pos));
    c += static_cast<int>(s.joints.back().channels.size());
  };
  add("Root", -1, Eigen::Vector3d::Zero(), true);  // channels 0..5
  add("Hips", 0, Eigen::Vector3d(0, 90, 0));       // 6..8
  add("Leg_L", 1, Eigen::Vector3d(10, 0, 0));      // 9..11
  add("Toe_L", 2, Eigen::Vector3d(0, -85, 5));     // 12..14
  add("Leg_R", 1, Eigen::Vector3d(-10, 0, 0));     // 15..17
  add("Toe_R", 4, Eigen::Vector3d(0, -85, 5));     // 18..20
  add("Spine", 1, Eigen::Vector3d(0, 15, 0));      // 21..23
  return s;
}

// A 30 fps walk: a 32-frame cycle of two steps, legs swinging in opposition
// about X, the spine rocking once per step (the same at every boundary).
Motion synthetic_walk(int frames) {
  Motion m;
  m.skeleton = walker_skeleton();
  m.frame_time_s = 1.0 / 30.0;
  m.values = MotionMatrix::Zero(frames, m.skeleton.channel_count());
  for (int t = 0; t < frames; ++t) {
    const double ph = 2 * kPi * t / 32.0;
    m.values(t, 2) = 4.0 * t;
    m.values(t, 10) = 25 * std::sin(ph);
    m.values(t, 13) = 10 * std::max(0.0, std::sin(ph));
    m.values(t, 16) = -25 * std::sin(ph);
    m.values(t, 19) = 10 * std::max(0.0, -std::sin(ph));
    m.values(t, 21) = 4 * std::cos(2 * ph);
  }
  return m;
}

TEST(MeanCycle, WarpsEachStepOntoItsSamplesIncludingTheEndFrame) {
  Skeleton s;
  s.joints.push_back(make_joint("R", -1, Eigen::Vector3d::Zero(), 0, false));
  MotionMatrix a(30, 3);
  for (int t = 0; t < 30; ++t) a.row(t) << t, 2.0 * t, 0.0;
  Cycle c;
  c.bounds = {0, 8, 24};
  const MotionMatrix m = mean_cycle(s, a, {c});
  ASSERT_EQ(m.rows(), 64);
  for (int i = 0; i < 32; ++i) {
    EXPECT_DOUBLE_EQ(m(i, 0), i * 8.0 / 32);            // 9 frames onto 32 samples
    EXPECT_DOUBLE_EQ(m(32 + i, 0), 8 + i * 16.0 / 32);  // 17 frames onto 32
  }
}

TEST(MeanCycle, AveragesRotationsCircularlyAndTranslationsPlainly) {
  Skeleton s;
  s.joints.push_back(
      make_joint("R", -1, Eigen::Vector3d::Zero(), 0, true));  // X Y Z pos, Z X Y rot
  MotionMatrix a = MotionMatrix::Zero(20, 6);
  for (int t = 0; t < 10; ++t) {
    a(t, 0) = 100;
    a(t, 3) = 179;
  }
  for (int t = 10; t < 20; ++t) {
    a(t, 0) = 200;
    a(t, 3) = -179;
  }
  Cycle c0, c1;
  c0.bounds = {0, 4, 8};
  c1.bounds = {10, 14, 18};
  const MotionMatrix m = mean_cycle(s, a, {c0, c1}, 4);
  ASSERT_EQ(m.rows(), 8);
  for (int r = 0; r < 8; ++r) {
    EXPECT_DOUBLE_EQ(m(r, 0), 150.0);
    EXPECT_DOUBLE_EQ(m(r, 3), 180.0);  // 179 + mean(0, wrap(-358)) = 179 + 1, not 0
  }
}

TEST(MeanCycle, NoCycleThrowsTheScorersMessage) {
  Skeleton s;
  s.joints.push_back(make_joint("R", -1, Eigen::Vector3d::Zero(), 0, false));
  try {
    mean_cycle(s, MotionMatrix::Zero(5, 3), {});
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "no complete gait cycle found");
  }
}

TEST(CycleDistance, RmsOfWrappedDifferencesOnTheChosenChannels) {
  MotionMatrix a = MotionMatrix::Zero(4, 3), b = MotionMatrix::Zero(4, 3);
  b.col(0).setConstant(3);
  b.col(1).setConstant(364);  // wraps to 4
  b.col(2).setConstant(50);   // not scored
  EXPECT_DOUBLE_EQ(cycle_distance(a, b, {1, 1, 0}), std::sqrt((9.0 + 16.0) / 2));
}

TEST(AtRate, SameRateIsUnchangedOtherRatesInterpolate) {
  MotionMatrix v(13, 1);
  for (int t = 0; t < 13; ++t) v(t, 0) = 3.0 * t;
  EXPECT_EQ(at_rate(v, 1 / 60.0, 1 / 60.0 + 5e-7), v);
  // 0 .. 0.2 s at 60 Hz onto 25 Hz: numpy.arange(0, 0.2 + 1e-9, 0.04), 6 points.
  const MotionMatrix w = at_rate(v, 1 / 60.0, 0.04);
  ASSERT_EQ(w.rows(), 6);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(w(i, 0), 3.0 * (i * 0.04) * 60, 1e-9);
}

TEST(Jerk, CubicHasConstantThirdDerivative) {
  const double ft = 0.05;
  MotionMatrix v(20, 2);
  for (int t = 0; t < 20; ++t) v.row(t) << std::pow(t * ft, 3), 1e6 * t;
  EXPECT_NEAR(jerk_rms(v, ft, {1, 0}), 6.0, 1e-6);
  EXPECT_TRUE(std::isnan(jerk_rms(v.topRows(3), ft, {1, 0})));
}

TEST(FootSkate, PlantedToesSlideAtTheRootSpeedAndToesWinOverFeet) {
  Skeleton s;
  s.joints.push_back(make_joint("Root", -1, Eigen::Vector3d::Zero(), 0, true));
  s.joints.push_back(make_joint("LeftFoot", 0, Eigen::Vector3d(0, -1, 0), 6, false));
  s.joints.push_back(make_joint("LeftToeBase", 1, Eigen::Vector3d(0, 0, 3), 9, false));
  Motion m;
  m.skeleton = s;
  m.frame_time_s = 0.1;
  m.values = MotionMatrix::Zero(10, 12);
  for (int t = 0; t < 10; ++t) {
    m.values(t, 0) = 2.0 * t;                 // sliding 20 units / s along X ...
    m.values(t, 1) = t < 5 ? 0.0 : 10.0;      // ... while down for frames 0..4
    m.values(t, 6) = t < 5 ? 0.0 : 30.0 * t;  // the foot joint spins; the toe is used
  }
  const std::optional<double> fs = foot_skate(m);
  ASSERT_TRUE(fs.has_value());
  EXPECT_NEAR(*fs, 20.0, 1e-9);
  Motion none = m;
  none.skeleton.joints[1].name = "Knee";
  none.skeleton.joints[2].name = "Tip";
  EXPECT_FALSE(foot_skate(none).has_value());
}

TEST(ScoreRestyle, IdenticalClipsScoreZeroDistanceAndNoGap) {
  const Motion w = synthetic_walk(240);
  const StyleScore s = score_restyle(w, w, w, w, &w);
  EXPECT_EQ(s.input_dist, 0.0);
  EXPECT_EQ(s.output_dist, 0.0);
  EXPECT_TRUE(s.has_floor);
  EXPECT_FALSE(s.gap_defined);  // den = 0 <= 1e-9
  EXPECT_GT(s.cycles_input, 3);
  EXPECT_EQ(s.cycles_input, s.cycles_output);
  EXPECT_DOUBLE_EQ(s.jerk_ratio, 1.0);
  EXPECT_TRUE(s.has_root_translation_change);
  EXPECT_EQ(s.root_translation_change, 0.0);
  EXPECT_EQ(s.frames_input, 240);
}

TEST(ScoreRestyle, ConstantOffsetOnOneScoredChannel) {
  const Motion w = synthetic_walk(240);
  Motion out = w;
  out.values.col(21).array() += 5.0;  // Spine.Z: z-normalised Φ and parity are unchanged
  out.values.col(0).array() += 0.25;
  const StyleScore s = score_restyle(w, w, out, w, nullptr);
  EXPECT_FALSE(s.has_floor);
  EXPECT_NEAR(s.output_dist, std::sqrt(25.0 / 15.0), 1e-9);  // 15 scored channels
  EXPECT_DOUBLE_EQ(s.root_translation_change, 0.25);
}

TEST(ScoreRestyle, ErrorsCarryTheScorersMessages) {
  const Motion w = synthetic_walk(240);
  Motion renamed = w;
  renamed.skeleton.joints[6].name = "Chest";
  try {
    score_restyle(w, w, renamed, w, nullptr);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("output: skeleton channels differ"), std::string::npos);
  }
  Motion short_ref = w;
  short_ref.values = w.values.topRows(40);
  try {
    score_restyle(short_ref, w, w, w, nullptr);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "too few steps for a reference");
  }
  Motion short_in = w;
  short_in.values = w.values.topRows(30);
  try {
    score_restyle(w, short_in, w, w, nullptr);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "input: no complete gait cycle found");
  }
}

// ---- Agreement with eval/stylescore.py on real takes ----

// The flat JSON object stylescore.py prints: numbers and null only.
std::map<std::string, std::optional<double>> parse_flat_json(const std::string& text) {
  std::map<std::string, std::optional<double>> out;
  size_t i = text.find('{');
  if (i == std::string::npos) throw std::runtime_error("no JSON object in: " + text);
  while (true) {
    const size_t k0 = text.find('"', i);
    if (k0 == std::string::npos) break;
    const size_t k1 = text.find('"', k0 + 1);
    const size_t colon = text.find(':', k1);
    size_t end = text.find_first_of(",}", colon);
    const std::string key = text.substr(k0 + 1, k1 - k0 - 1);
    std::string val = text.substr(colon + 1, end - colon - 1);
    val.erase(0, val.find_first_not_of(' '));
    if (val == "null")
      out[key] = std::nullopt;
    else
      out[key] = std::stod(val);
    i = end;
  }
  return out;
}

std::map<std::string, std::optional<double>> as_fields(const StyleScore& s) {
  std::map<std::string, std::optional<double>> f = {
      {"input_dist", s.input_dist},
      {"output_dist", s.output_dist},
      {"cycles_input", s.cycles_input},
      {"cycles_output", s.cycles_output},
      {"cycles_truth", s.cycles_truth},
      {"jerk_input", s.jerk_input},
      {"jerk_truth", s.jerk_truth},
      {"jerk_output", s.jerk_output},
      {"jerk_ratio", s.jerk_ratio},
      {"frames_input", s.frames_input},
      {"frames_output", s.frames_output},
      {"frame_time_input", s.frame_time_input_s},
      {"frame_time_output", s.frame_time_output_s},
  };
  if (s.has_floor) {
    f["floor_dist"] = s.floor_dist;
    f["gap_closed"] = s.gap_defined ? std::optional<double>(s.gap_closed) : std::nullopt;
  }
  if (s.has_foot_skate) {
    f["foot_skate_input"] = s.foot_skate_input;
    f["foot_skate_output"] = s.foot_skate_output;
    f["foot_skate_ratio"] = s.foot_skate_ratio;
  }
  if (s.has_root_translation_change) f["root_translation_change"] = s.root_translation_change;
  return f;
}

bool python_has_scipy() {
  return std::system("/usr/bin/python3 -c 'import numpy, scipy.signal' >/dev/null 2>&1") == 0;
}

// Runs a command, returning its exit status and what it printed on stdout and stderr.
std::pair<int, std::string> run(const std::string& cmd) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) throw std::runtime_error("popen failed: " + cmd);
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

struct Combo {
  std::string ref, input, output, truth, other;  // other may be ""
};

TEST(ScoreRestyle, AgreesWithStylescorePyOnRealTakes) {
  RESTYLE_REQUIRE_DATA(dir, "bandai-2");
  if (!python_has_scipy()) GTEST_SKIP() << "/usr/bin/python3 lacks numpy or scipy; skipped";
  const std::string scorer = dir.substr(0, dir.rfind("/data/")) + "/eval/stylescore.py";
  auto take = [&](const std::string& name) { return dir + "/dataset-2_" + name + ".bvh"; };

  // Derived clips, written once and read by both scorers: an output at half
  // the frame rate (exercises at_rate), an output whose root moved (exercises
  // root_translation_change), and truncated clips for the error paths.
  const std::string tmp = test::temp_dir("score");
  {
    Motion m = io::read_bvh(take("walk_normal_004"));
    Motion half = m;
    half.frame_time_s = 2 * m.frame_time_s;
    half.values.resize((m.frame_count() + 1) / 2, m.channel_count());
    for (Eigen::Index r = 0; r < half.values.rows(); ++r) half.values.row(r) = m.values.row(2 * r);
    io::write_bvh(tmp + "/walk_half_rate.bvh", half);
    Motion in = io::read_bvh(take("walk_normal_002"));
    Motion moved = in;
    moved.values.col(0).array() += 0.5;
    moved.values.col(in.skeleton.joints[3].first_channel + 4).array() += 7.0;
    io::write_bvh(tmp + "/walk_moved.bvh", moved);
    Motion run = io::read_bvh(take("run_normal_001"));
    Motion short_run = run;
    short_run.values = run.values.topRows(12);
    io::write_bvh(tmp + "/run_short.bvh", short_run);
  }

  const std::vector<Combo> combos = {
      // walk, odd reference, even input, another normal take as the output
      {take("walk_normal_001"), take("walk_normal_002"), take("walk_normal_004"),
       take("walk_elderly_002"), take("walk_elderly_004")},
      // walk, odd input, a real exhausted take as the output
      {take("walk_normal_001"), take("walk_normal_003"), take("walk_exhausted_003"),
       take("walk_exhausted_001"), take("walk_exhausted_005")},
      // even reference; elderly walks with their extra shallow minima
      {take("walk_normal_006"), take("walk_normal_005"), take("walk_elderly_006"),
       take("walk_elderly_001"), take("walk_elderly_003")},
      // a reference whose own step estimate lands on the whole cycle (32
      // frames): every boundary then has the same parity and the scorer finds
      // no cycle in the truth, an error combination
      {take("walk_exhausted_006"), take("walk_normal_002"), take("walk_exhausted_002"),
       take("walk_exhausted_004"), ""},
      {take("walk_normal_003"), take("walk_normal_004"), take("walk_youthful_004"),
       take("walk_youthful_003"), take("walk_youthful_006")},
      {take("walk_normal_002"), take("walk_normal_001"), take("walk_elderly_004"),
       take("walk_elderly_005"), take("walk_elderly_002")},
      // runs: short clips, few cycles
      {take("run_normal_006"), take("run_normal_005"), take("run_exhausted_001"),
       take("run_exhausted_003"), take("run_exhausted_004")},
      {take("run_normal_001"), take("run_normal_002"), take("run_normal_005"),
       take("run_active_001"), take("run_active_003")},
      {take("run_normal_003"), take("run_normal_004"), take("run_feminine_004"),
       take("run_feminine_001"), take("run_feminine_003")},
      {take("run_normal_002"), take("run_normal_006"), take("run_exhausted_002"),
       take("run_exhausted_006"), ""},
      {take("run_normal_005"), take("run_normal_003"), take("run_elderly_003"),
       take("run_elderly_002"), take("run_elderly_005")},
      // the output is the truth itself: output_dist = 0
      {take("run_normal_004"), take("run_normal_001"), take("run_masculine_002"),
       take("run_masculine_002"), take("run_masculine_005")},
      // derived outputs
      {take("walk_normal_001"), take("walk_normal_002"), tmp + "/walk_half_rate.bvh",
       take("walk_feminine_002"), take("walk_feminine_005")},
      {take("walk_normal_001"), take("walk_normal_002"), tmp + "/walk_moved.bvh",
       take("walk_masculine_002"), take("walk_masculine_004")},
      // error paths: a reference too short for 4 steps, an input with no cycle
      // (the exhausted reference above, whose step is a whole cycle, also ends
      // in "no complete gait cycle found" for its truth)
      {tmp + "/run_short.bvh", take("run_normal_002"), take("run_normal_005"),
       take("run_active_001"), ""},
      {take("walk_normal_001"), tmp + "/run_short.bvh", take("walk_normal_004"),
       take("walk_elderly_002"), ""},
  };

  double worst = 0;
  std::string worst_what = "none";
  int compared = 0, errors = 0;
  for (const Combo& c : combos) {
    std::ostringstream cmd;
    cmd << "/usr/bin/python3 " << scorer << " --base-ref " << c.ref << " --input " << c.input
        << " --output " << c.output << " --truth " << c.truth;
    if (!c.other.empty()) cmd << " --truth-other " << c.other;
    cmd << " --json";
    const auto [status, text] = run(cmd.str());
    const Motion ref = io::read_bvh(c.ref), in = io::read_bvh(c.input),
                 out = io::read_bvh(c.output), tru = io::read_bvh(c.truth);
    std::optional<Motion> oth;
    if (!c.other.empty()) oth = io::read_bvh(c.other);
    SCOPED_TRACE(cmd.str());
    if (status != 0) {
      // The scorer exited with a message; the port must throw the same one.
      ++errors;
      std::cout << "stylescore.py exited " << status << ": " << text;
      try {
        score_restyle(ref, in, out, tru, oth ? &*oth : nullptr);
        ADD_FAILURE() << "stylescore.py failed but score_restyle did not: " << text;
      } catch (const std::runtime_error& e) {
        std::string msg = e.what();
        msg = msg.substr(msg.find(':') == std::string::npos ? 0 : msg.rfind(": ") + 2);
        EXPECT_NE(text.find(msg), std::string::npos)
            << "ours: " << e.what() << "\ntheirs: " << text;
      }
      continue;
    }
    const auto want = parse_flat_json(text);
    const auto got = as_fields(score_restyle(ref, in, out, tru, oth ? &*oth : nullptr));
    ++compared;
    for (const auto& [key, value] : want) {
      auto it = got.find(key);
      ASSERT_NE(it, got.end()) << "missing field " << key;
      ASSERT_EQ(it->second.has_value(), value.has_value()) << key;
      if (!value) continue;
      const double a = *it->second, b = *value;
      const double scale = std::max(std::fabs(a), std::fabs(b));
      // Relative, with a floor far below any reported magnitude so that an
      // exact zero on both sides compares as agreement.
      const double rel = std::fabs(a - b) / std::max(scale, 1e-6);
      EXPECT_LE(rel, 1e-6) << key << ": ours " << a << ", stylescore.py " << b;
      if (rel > worst) {
        worst = rel;
        worst_what = key + " in " + cmd.str();
      }
    }
    for (const auto& kv : got) EXPECT_TRUE(want.count(kv.first)) << "extra field " << kv.first;
  }
  std::cout << "stylescore.py agreement: " << compared << " scored combinations, " << errors
            << " error combinations; worst relative difference " << worst << " (" << worst_what
            << ")\n";
  RecordProperty("worst_relative_difference", std::to_string(worst));
  EXPECT_EQ(errors, 3);
}

// The scorer's own segmentation of each clip, one field a line:
// "period_s P", then per clip "own N", "phi ...", "minima ...", "cycles s m e ...".
constexpr const char* kSegmentDump = R"(import sys
sys.path.insert(0, sys.argv[1])
import stylescore as S
ref = S.load_bvh(sys.argv[2]); mask = S.score_mask(ref); par = S.Parity(ref, mask)
print('period_s', repr(par.period_s))
for p in sys.argv[3:]:
    c = S.load_bvh(p); phi = S.speed(c, mask)
    print('own', S.step_period(phi, 1.0 / c['ft']))
    print('phi', ' '.join(repr(float(v)) for v in phi))
    print('minima', ' '.join(str(i) for i in S.boundaries(c, mask, par.period_s)))
    print('cycles', ' '.join(str(int(i)) for cyc in par.cycles(c) for i in cyc))
)";

std::vector<double> numbers_after(std::istream& in, const std::string& tag) {
  std::string line, word;
  std::getline(in, line);
  std::istringstream ls(line);
  ls >> word;
  if (word != tag) throw std::runtime_error("expected '" + tag + "', got: " + line);
  std::vector<double> out;
  for (double v; ls >> v;) out.push_back(v);
  return out;
}

TEST(Segment, MatchesStylescorePyBoundariesAndCyclesOnRealTakes) {
  RESTYLE_REQUIRE_DATA(dir, "bandai-2");
  if (!python_has_scipy()) GTEST_SKIP() << "/usr/bin/python3 lacks numpy or scipy; skipped";
  const std::string eval_dir = dir.substr(0, dir.rfind("/data/")) + "/eval";
  const std::string script = test::temp_dir("segdump") + "/dump.py";
  {
    FILE* f = std::fopen(script.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(kSegmentDump, f);
    std::fclose(f);
  }
  auto take = [&](const std::string& name) { return dir + "/dataset-2_" + name + ".bvh"; };
  const std::vector<std::pair<std::string, std::vector<std::string>>> sets = {
      {"walk_normal_001",
       {"walk_normal_002", "walk_normal_003", "walk_elderly_001", "walk_elderly_004",
        "walk_exhausted_005", "walk_exhausted_006", "walk_feminine_002"}},
      {"run_normal_002",
       {"run_normal_001", "run_active_002", "run_elderly_003", "run_exhausted_001",
        "run_youthful_005"}},
  };
  double worst_phi = 0;
  int clips = 0;
  for (const auto& [ref_name, names] : sets) {
    std::string cmd = "/usr/bin/python3 " + script + " " + eval_dir + " " + take(ref_name);
    for (const std::string& n : names) cmd += " " + take(n);
    const auto [status, text] = run(cmd);
    ASSERT_EQ(status, 0) << text;
    std::istringstream in(text);
    const ScoreReference ref = make_score_reference(io::read_bvh(take(ref_name)));
    EXPECT_NEAR(ref.step_period_s, numbers_after(in, "period_s").at(0), 1e-12);
    for (const std::string& n : names) {
      SCOPED_TRACE(n);
      const Motion m = io::read_bvh(take(n));
      const MotionMatrix u = unwrap_rotations(m);
      const Segmentation s = segment(u, m.fps(), ref.channels, &ref.parity, ref.step_period_s, 2);
      EXPECT_EQ(step_period_frames(s.phi, m.fps()), numbers_after(in, "own").at(0));
      const std::vector<double> phi = numbers_after(in, "phi");
      ASSERT_EQ(static_cast<Eigen::Index>(phi.size()), s.phi.size());
      for (size_t t = 0; t < phi.size(); ++t) {
        const double d = std::fabs(phi[t] - s.phi[static_cast<Eigen::Index>(t)]);
        worst_phi = std::max(worst_phi, d / std::max(std::fabs(phi[t]), 1e-6));
      }
      const std::vector<double> minima = numbers_after(in, "minima");
      EXPECT_EQ(std::vector<double>(s.minima.begin(), s.minima.end()), minima);
      std::vector<double> cycles;
      for (const Cycle& c : s.cycles) cycles.insert(cycles.end(), c.bounds.begin(), c.bounds.end());
      EXPECT_EQ(cycles, numbers_after(in, "cycles"));
      ++clips;
    }
  }
  std::cout << "stylescore.py segmentation: " << clips << " clips, worst relative Φ difference "
            << worst_phi << "\n";
  EXPECT_LE(worst_phi, 1e-9);
}

}  // namespace
}  // namespace restyle
