// SPDX-License-Identifier: MIT
#include "restyle/core/segmentation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "restyle/core/angles.hpp"

namespace restyle {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::VectorXd vec(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// Golden coefficients from scipy 1.10.1: butter(2, min(0.99, 6 / (fps / 2))).
// The closed form and scipy's zpk route differ only by rounding: within 1e-14.
struct ButterGolden {
  double fps;
  double b[3];
  double a[3];
};
constexpr ButterGolden kButter[] = {
    {30.0,
     {0.20657208382614792, 0.41314416765229584, 0.20657208382614792},
     {1.0, -0.3695273773512414, 0.19581571265583306}},
    {20.0,
     {0.39133577250176854, 0.7826715450035371, 0.39133577250176854},
     {1.0, 0.3695273773512411, 0.19581571265583297}},
    {120.0,
     {0.020083365564211236, 0.04016673112842247, 0.020083365564211236},
     {1.0, -1.5610180758007182, 0.6413515380575631}},
    // 6 Hz is above 0.99 of Nyquist at 10 fps: the cutoff is clipped.
    {10.0,
     {0.9780304792065597, 1.9560609584131194, 0.9780304792065597},
     {1.0, 1.9555782403150355, 0.9565436765112033}},
};

TEST(Butterworth, MatchesScipyCoefficients) {
  for (const ButterGolden& g : kButter) {
    const Biquad f = butter2_lowpass(6.0, g.fps);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(f.b[i], g.b[i], 1e-14) << "fps " << g.fps << " b" << i;
      EXPECT_NEAR(f.a[i], g.a[i], 1e-14) << "fps " << g.fps << " a" << i;
    }
  }
}

// What Φ is smoothed with is scipy's design to the bit at the rates of the
// two data sets and of this project's streams (the closed form above is not:
// at 120 fps its b differs in the last bit). A minimum of Φ that ties to the
// last bit then falls where eval/stylescore.py finds it.
TEST(Butterworth, TheScipyDesignIsScipysToTheBit) {
  for (const ButterGolden& g : kButter) {
    const Biquad f = butter2_lowpass_scipy(6.0, g.fps);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(f.b[i], g.b[i]) << "fps " << g.fps << " b" << i;
      EXPECT_EQ(f.a[i], g.a[i]) << "fps " << g.fps << " a" << i;
    }
  }
  // scipy.signal.filtfilt(*butter(2, min(0.99, 6 / (fps / 2))), x) for
  // x_i = (i % 7) 0.37 + (i % 3) 1.1 + 0.05 i, i < 40 (scipy 1.10.1, this
  // machine kind), at samples 0, 1, 10, 20 and 39: the step state lfilter_zi
  // solved as LAPACK solves it, so the padded ends agree to the bit too.
  std::vector<double> x(40);
  for (int i = 0; i < 40; ++i)
    x[static_cast<size_t>(i)] = (i % 7) * 0.37 + (i % 3) * 1.1 + 0.05 * i;
  const struct {
    double fps;
    double y[5];
  } golden[] = {{30.0,
                 {-8.234670365858676e-05, 1.3839987815926966, 2.709674409611342, 3.5909239589634576,
                  3.4304612618526567}},
                {120.0,
                 {-0.05731071222090172, 0.4765377197018236, 2.8611414966963875, 3.2249521222700435,
                  3.4432296079613876}}};
  const int at[] = {0, 1, 10, 20, 39};
  for (const auto& g : golden) {
    const Eigen::VectorXd y = filtfilt(butter2_lowpass_scipy(6.0, g.fps), vec(x));
    for (int k = 0; k < 5; ++k)
      EXPECT_EQ(y[at[k]], g.y[k]) << "fps " << g.fps << " sample " << at[k];
  }
}

// numpy.sum's order: 0.1 ten times is 1.0 there (eight running sums), not
// the 0.9999999999999999 of adding in turn; a thousand times, 100.00000000000001
// (halves at multiples of 8) against 99.9999999999986.
TEST(PairwiseSum, AddsInNumpysOrder) {
  const std::vector<double> tenth(1000, 0.1);
  EXPECT_EQ(pairwise_sum(tenth.data(), 10, 1), 1.0);
  EXPECT_EQ(pairwise_sum(tenth.data(), 1000, 1), 100.00000000000001);
  double in_turn = 0;
  for (double v : tenth) in_turn += v;
  EXPECT_NE(in_turn, 100.00000000000001);
  // Past 8,192 values numpy adds blocks of 8,192 in turn: 0.1 twenty
  // thousand times is 2000.0000000000005 there, 1999.9999999999998 summed
  // pairwise throughout; the harmonic series to 1/20000, 10.480728217229329.
  const std::vector<double> many(20000, 0.1);
  EXPECT_EQ(pairwise_sum(many.data(), 20000, 1), 2000.0000000000005);
  std::vector<double> harmonic(20000);
  for (int i = 0; i < 20000; ++i) harmonic[static_cast<size_t>(i)] = 1.0 / (i + 1);
  EXPECT_EQ(pairwise_sum(harmonic.data(), 20000, 1), 10.480728217229329);
  // Strided: every other value of 0, 1, 2, ...: 0 + 2 + 4 + ... exact.
  std::vector<double> ramp(300);
  for (int i = 0; i < 300; ++i) ramp[static_cast<size_t>(i)] = i;
  EXPECT_EQ(pairwise_sum(ramp.data(), 150, 2), 2.0 * (149 * 150 / 2));
  EXPECT_EQ(pairwise_sum(ramp.data(), 0, 1), 0.0);
}

// x_i = sin(0.7 i) + 0.1 i + (0.5 when i % 3 == 0); golden output of
// scipy.signal.filtfilt(*butter(2, 0.4), x) (scipy 1.10.1). Tolerance 1e-9.
const std::vector<double> kFiltIn = {0.5,
                                     0.744217687237691,
                                     1.18544972998846,
                                     1.663209366648874,
                                     0.7349881501559051,
                                     0.1492167723103801,
                                     0.22842422758641245,
                                     -0.28245261262433263,
                                     0.16873336212767853,
                                     1.4168139004843496,
                                     1.656986598718789,
                                     2.088168233877,
                                     2.5545989080882814,
                                     1.6190983623493522,
                                     1.0335208707480734,
                                     1.12030424002833,
                                     0.6208222708486827,
                                     1.0818628877629655,
                                     2.3336230472211366,
                                     2.5695697621966014};
const std::vector<double> kFiltOut = {
    0.5000262109682724,  0.9041925400615141, 1.238401133984079,    1.262594328204268,
    0.8768583254765793,  0.3370035177423836, -0.04085605780300813, -0.06227316706060861,
    0.36771505369964125, 1.0923906531010361, 1.7794616321412933,   2.190791383305813,
    2.1797092890154572,  1.760346592600957,  1.2166324853305936,   0.8553357519427691,
    0.8543690631677556,  1.27661569734804,   1.9332914263063898,   2.5697020387775176};
// The first 10 samples alone: the shortest signal scipy accepts (len > padlen 9).
const std::vector<double> kFiltOut10 = {
    0.4999141372060478, 0.903710274191409,   1.2380633843773474,   1.264419810638134,
    0.8820280604748025, 0.33743696703241877, -0.06643911010722568, -0.11276496559176069,
    0.4030796846648029, 1.4169815503311076};

TEST(Filtfilt, MatchesScipyGolden) {
  const Biquad f = butter2_lowpass(6.0, 30.0);
  const Eigen::VectorXd y = filtfilt(f, vec(kFiltIn));
  ASSERT_EQ(y.size(), static_cast<Eigen::Index>(kFiltOut.size()));
  for (size_t i = 0; i < kFiltOut.size(); ++i)
    EXPECT_NEAR(y[static_cast<Eigen::Index>(i)], kFiltOut[i], 1e-9) << i;
}

TEST(Filtfilt, MatchesScipyOnTheShortestPaddableSignal) {
  const Biquad f = butter2_lowpass(6.0, 30.0);
  const std::vector<double> x(kFiltIn.begin(), kFiltIn.begin() + 10);
  const Eigen::VectorXd y = filtfilt(f, vec(x));
  ASSERT_EQ(y.size(), 10);
  for (size_t i = 0; i < 10; ++i) EXPECT_NEAR(y[static_cast<Eigen::Index>(i)], kFiltOut10[i], 1e-9);
}

TEST(Filtfilt, SignalsNoLongerThanThePadAreReturnedUnsmoothed) {
  // scipy raises here; restyle documents "no smoothing" instead.
  const Biquad f = butter2_lowpass(6.0, 30.0);
  for (int n : {0, 1, 2, 9}) {
    const std::vector<double> x(kFiltIn.begin(), kFiltIn.begin() + n);
    const Eigen::VectorXd y = filtfilt(f, vec(x));
    ASSERT_EQ(y.size(), n);
    for (int i = 0; i < n; ++i) EXPECT_EQ(y[i], x[static_cast<size_t>(i)]);
  }
}

TEST(Filtfilt, ConstantPassesThroughWithoutRinging) {
  const Biquad f = butter2_lowpass(6.0, 30.0);
  const Eigen::VectorXd y = filtfilt(f, Eigen::VectorXd::Constant(40, 3.5));
  for (Eigen::Index i = 0; i < y.size(); ++i) EXPECT_NEAR(y[i], 3.5, 1e-12);
}

// A skeleton of `joints` joints, each with Z X Y rotation channels; the root
// has X Y Z position channels first.
Skeleton chain_skeleton(int joints) {
  Skeleton s;
  int first = 0;
  for (int j = 0; j < joints; ++j) {
    Joint joint;
    joint.name = "J" + std::to_string(j);
    joint.parent = j - 1;
    joint.first_channel = first;
    if (j == 0) joint.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition};
    for (Channel c : {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation})
      joint.channels.push_back(c);
    first += static_cast<int>(joint.channels.size());
    s.joints.push_back(joint);
  }
  return s;
}

TEST(PhiChannels, DefaultSkipsTheFirstTwoJointsAndTranslations) {
  const Skeleton s = chain_skeleton(4);  // 6 + 3 + 3 + 3 channels
  const std::vector<char> m = default_phi_channels(s);
  const std::vector<char> want = {0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1};
  EXPECT_EQ(m, want);
}

TEST(ChannelStats, PopulationStandardDeviation) {
  MotionMatrix a(4, 2);
  a << 1, 10, 2, 10, 3, 10, 4, 10;
  const ChannelStats s = channel_stats(a);
  EXPECT_DOUBLE_EQ(s.mean[0], 2.5);
  EXPECT_DOUBLE_EQ(s.std[0], std::sqrt(1.25));  // ddof 0, not sqrt(5 / 3)
  EXPECT_DOUBLE_EQ(s.std[1], 0.0);
}

TEST(NetVelocity, SumsAbsoluteNormalisedDifferencesAndRepeatsTheFirst) {
  // Six frames: too short to smooth, so Φ is eq. 7 itself.
  MotionMatrix a(6, 3);
  a << 0, 0, 100, 1, 2, -50, 0, 4, 7, 1, 6, 1, 0, 8, 3, 1, 10, 9;
  const std::vector<char> ch = {1, 1, 0};  // the third channel is not counted
  const ChannelStats s = channel_stats(a);
  const Eigen::VectorXd phi = net_velocity(a, 30.0, ch, s);
  ASSERT_EQ(phi.size(), 6);
  auto z = [&](int t, int c) { return (a(t, c) - s.mean[c]) / (s.std[c] + 1e-6); };
  for (int t = 1; t < 6; ++t) {
    const double want = std::fabs(z(t, 0) - z(t - 1, 0)) + std::fabs(z(t, 1) - z(t - 1, 1));
    EXPECT_DOUBLE_EQ(phi[t], want) << t;
  }
  EXPECT_EQ(phi[0], phi[1]);
}

TEST(NetVelocity, SignedSumLetsOpposedChannelsCancel) {
  MotionMatrix a(6, 2);
  for (int t = 0; t < 6; ++t) {
    a(t, 0) = t;
    a(t, 1) = -t;
  }
  PhiOptions o;
  o.signed_sum = true;
  const Eigen::VectorXd phi = net_velocity(a, 30.0, {1, 1}, channel_stats(a), o);
  for (Eigen::Index t = 0; t < phi.size(); ++t) EXPECT_NEAR(phi[t], 0.0, 1e-12);
}

TEST(NetVelocity, ClipsOfOneOrNoFrameHaveZeroPhi) {
  for (int n : {0, 1}) {
    MotionMatrix a = MotionMatrix::Constant(n, 2, 5.0);
    const Eigen::VectorXd phi = net_velocity(a, 30.0, {1, 1}, channel_stats(a));
    ASSERT_EQ(phi.size(), n);
    if (n) {
      EXPECT_EQ(phi[0], 0.0);
    }
  }
}

TEST(NetVelocity, LongClipIsTheFiltfiltOfTheRawSum) {
  MotionMatrix a(40, 1);
  for (int t = 0; t < 40; ++t) a(t, 0) = 30 * std::sin(2 * kPi * t / 16.0);
  const ChannelStats s = channel_stats(a);
  PhiOptions raw;
  raw.smooth_hz = 6.0;
  Eigen::VectorXd v(40);
  for (int t = 1; t < 40; ++t)
    v[t] = std::fabs((a(t, 0) - s.mean[0]) / (s.std[0] + 1e-6) -
                     (a(t - 1, 0) - s.mean[0]) / (s.std[0] + 1e-6));
  v[0] = v[1];
  const Eigen::VectorXd want = filtfilt(butter2_lowpass(6.0, 30.0), v);
  const Eigen::VectorXd phi = net_velocity(a, 30.0, {1}, s, raw);
  for (int t = 0; t < 40; ++t) EXPECT_DOUBLE_EQ(phi[t], want[t]);
}

TEST(StepPeriod, FindsTheFirstClearPeakNotTheHigherCyclePeak) {
  // Alternating step heights: the autocorrelation peaks at the step (16,
  // 129.8) and higher at the cycle (32, 148.2); the step is wanted.
  Eigen::VectorXd phi(300);
  for (int t = 0; t < 300; ++t)
    phi[t] = std::cos(2 * kPi * t / 16.0) + 0.3 * std::cos(2 * kPi * t / 32.0);
  EXPECT_EQ(step_period_frames(phi, 30.0), 16);
  EXPECT_EQ(step_period_frames(phi, 1.0 / 0.0333333), 16);
}

TEST(StepPeriod, FallsBackToTheWindowMaximumAndTruncatesItsBounds) {
  // A ramp's autocorrelation only falls: no peak, so the window's first lag,
  // int(0.2 * fps), which truncates (stylescore.py gives 6 and 5).
  Eigen::VectorXd ramp(100);
  for (int t = 0; t < 100; ++t) ramp[t] = t;
  EXPECT_EQ(step_period_frames(ramp, 1.0 / 0.0333333), 6);
  EXPECT_EQ(step_period_frames(ramp, 29.99), 5);
}

TEST(StepPeriod, ClipShorterThanTheWindowGivesTheLowerBound) {
  // The scorer raises (argmax of nothing); restyle returns int(0.2 * fps).
  Eigen::VectorXd phi(5);
  phi << 1, 0, 1, 0, 1;
  EXPECT_EQ(step_period_frames(phi, 30.0), 6);
}

TEST(Minima, OfTwoCloseMinimaTheLowerIsKept) {
  const Eigen::VectorXd phi = vec({5, 1, 5, 0.5, 5, 5, 5, 2, 5, 5, 5, 0.2, 5});
  EXPECT_EQ(find_minima(phi, 0.0), (std::vector<int>{1, 3, 7, 11}));
  EXPECT_EQ(find_minima(phi, 3.0), (std::vector<int>{3, 7, 11}));
  // 7 is 4 frames after 3 and higher: dropped; 11 is 8 after 3: kept.
  EXPECT_EQ(find_minima(phi, 4.5), (std::vector<int>{3, 11}));
}

TEST(Minima, SpacingIsMeasuredFromTheSurvivor) {
  // 5 is 4 frames after the first minimum but 2 after the one that replaced
  // it, so it competes with (and beats) the survivor instead of being added.
  const Eigen::VectorXd phi = vec({5, 1, 5, 0.5, 5, 0.4, 5});
  EXPECT_EQ(find_minima(phi, 3.0), (std::vector<int>{5}));
}

TEST(Minima, FractionalGapComparesAsAFloat) {
  const Eigen::VectorXd phi = vec({5, 1, 5, 2, 5, 5, 3, 5});
  EXPECT_EQ(find_minima(phi, 2.0), (std::vector<int>{1, 3, 6}));  // 2 >= 2: kept
  EXPECT_EQ(find_minima(phi, 2.01), (std::vector<int>{1, 6}));    // 2 < 2.01: merged
}

TEST(Minima, PlateauCountsItsLastFrameAndEndsNeverCount) {
  EXPECT_EQ(find_minima(vec({3, 1, 1, 3}), 0.0), (std::vector<int>{2}));
  EXPECT_TRUE(find_minima(vec({0, 1, 2, 1, 0}), 0.0).empty());
  EXPECT_TRUE(find_minima(vec({0, 1}), 0.0).empty());
}

// Boundary poses on channel 0: even ones near +10, odd ones near -10;
// channel 1 holds noise the parity must weigh little; channel 2 is unused.
MotionMatrix parity_poses(const std::vector<double>& ch0) {
  MotionMatrix a(static_cast<Eigen::Index>(ch0.size()), 3);
  for (size_t i = 0; i < ch0.size(); ++i) {
    const Eigen::Index r = static_cast<Eigen::Index>(i);
    a(r, 0) = ch0[i];
    a(r, 1) = static_cast<double>(i % 3) * 0.1;
    a(r, 2) = 1000.0 * static_cast<double>(i);
  }
  return a;
}

TEST(Parity, ReferenceFromAlternatingBoundaries) {
  const MotionMatrix a = parity_poses({10, -10, 12, -12, 8});
  const ParityReference ref = make_parity_reference(a, {0, 1, 2, 3, 4}, {1, 1, 0});
  EXPECT_NEAR(ref.mid[0], -0.5, 1e-12);  // m0 = 10, m1 = -11: mid -0.5
  EXPECT_NEAR(ref.dir[0], 21.0, 1e-12);  // 10 - (-11)
  EXPECT_EQ(ref.mid[2], 0.0);
  EXPECT_EQ(ref.dir[2], 0.0);
}

TEST(Parity, ReferenceAcrossTheSeam) {
  // 170 and -170 are 20 degrees apart across +/-180, not 340.
  const MotionMatrix a = parity_poses({170, -170, 170, -170});
  const ParityReference ref = make_parity_reference(a, {0, 1, 2, 3}, {1, 0, 0});
  EXPECT_NEAR(ref.dir[0], -20.0, 1e-12);
  EXPECT_NEAR(wrap_deg(ref.mid[0]), -180.0, 1e-12);
  const double p0 = 175, p1 = -175;
  EXPECT_GT(parity_score(ref, &p0), 0.0);
  EXPECT_LT(parity_score(ref, &p1), 0.0);
}

TEST(Parity, TooFewReferenceBoundariesThrow) {
  const MotionMatrix a = parity_poses({10, -10, 10});
  try {
    make_parity_reference(a, {0, 1, 2}, {1, 0, 0});
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "too few steps for a reference");
  }
}

TEST(Parity, LabelsAlternateAndTheWeakerOfTwoSameSidedIsDropped) {
  const MotionMatrix ref_poses = parity_poses({10, -10, 10, -10});
  const ParityReference ref = make_parity_reference(ref_poses, {0, 1, 2, 3}, {1, 0, 0});
  // Frames 0..6: +9, -11, -2 (weak, same side as -11: dropped), +12,
  // -9, -12 (same side, stronger: replaces -9), +3.
  const MotionMatrix a = parity_poses({9, -11, -2, 12, -9, -12, 3});
  const LabelledBoundaries b = label_boundaries(a, {0, 1, 2, 3, 4, 5, 6}, ref);
  EXPECT_EQ(b.frames, (std::vector<int>{0, 1, 3, 5, 6}));
  EXPECT_EQ(b.parity, (std::vector<int>{0, 1, 0, 1, 0}));
}

TEST(Parity, ZeroScoreIsParityOne) {
  const MotionMatrix ref_poses = parity_poses({10, -10, 10, -10});
  const ParityReference ref = make_parity_reference(ref_poses, {0, 1, 2, 3}, {1, 0, 0});
  const double pose = 0.0;
  EXPECT_EQ(parity_score(ref, &pose), 0.0);
  const LabelledBoundaries b = label_boundaries(parity_poses({0}), {0}, ref);
  EXPECT_EQ(b.parity, (std::vector<int>{1}));
}

TEST(Cycles, TwoStepCyclesStartOnParityZero) {
  LabelledBoundaries b;
  b.frames = {0, 10, 20, 30, 40, 50};
  b.parity = {1, 0, 1, 0, 1, 0};
  const std::vector<Cycle> c = cycles_of(b, 2);
  // stylescore: (bb[i], bb[i+1], bb[i+2]) for lab[i] == 0, i < len - 2.
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].bounds, (std::vector<int>{10, 20, 30}));
  EXPECT_EQ(c[1].bounds, (std::vector<int>{30, 40, 50}));
}

TEST(Cycles, OneStepCyclesAreEveryNeighbourPair) {
  LabelledBoundaries b;
  b.frames = {3, 9, 14};
  b.parity = {1, 0, 1};
  const std::vector<Cycle> c = cycles_of(b, 1);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].bounds, (std::vector<int>{3, 9}));
  EXPECT_EQ(c[1].bounds, (std::vector<int>{9, 14}));
}

TEST(Cycles, TooFewBoundariesGiveNoCycleAndKMustBePositive) {
  LabelledBoundaries b;
  b.frames = {0, 10};
  b.parity = {0, 1};
  EXPECT_TRUE(cycles_of(b, 2).empty());
  EXPECT_TRUE(cycles_of(LabelledBoundaries{}, 1).empty());
  EXPECT_THROW(cycles_of(b, 0), std::invalid_argument);
}

// A synthetic walk at 30 fps: a 32-frame cycle of two 16-frame steps; the
// legs swing in opposition, so boundary poses alternate. `shuffle` adds a
// slow mid-step hesitation (an elderly walk's extra shallow minima).
Motion synthetic_walk(int frames, double shuffle) {
  Motion m;
  m.skeleton = chain_skeleton(5);
  m.frame_time_s = 1.0 / 30.0;
  m.values = MotionMatrix::Zero(frames, m.skeleton.channel_count());
  for (int t = 0; t < frames; ++t) {
    const double ph = 2 * kPi * t / 32.0;
    m.values(t, 2) = 3.0 * t;                                           // root forward
    m.values(t, 10) = 25 * std::sin(ph) + shuffle * std::sin(3 * ph);   // J2.X, left leg
    m.values(t, 13) = -25 * std::sin(ph) - shuffle * std::sin(3 * ph);  // J3.X, right leg
    m.values(t, 15) = 10 * std::sin(ph) + 4 * std::cos(2 * ph);         // J4.Z
  }
  return m;
}

TEST(Segment, WalkIsCutIntoAlternatingStepsAtTheSpeedMinima) {
  const Motion m = synthetic_walk(200, 0.0);
  const std::vector<char> ch = default_phi_channels(m.skeleton);
  const Segmentation own = segment(m.values, m.fps(), ch, nullptr, 0.0, 2);
  EXPECT_EQ(step_period_frames(own.phi, m.fps()), 16);
  ASSERT_GE(own.minima.size(), 10u);
  // The speed's zeros fall between frames, so a step is 16 frames give or take one.
  for (size_t i = 1; i < own.minima.size(); ++i)
    EXPECT_NEAR(own.minima[i] - own.minima[i - 1], 16, 1);
  const ParityReference ref = make_parity_reference(m.values, own.minima, ch);
  const Segmentation s = segment(m.values, m.fps(), ch, &ref, 16 / 30.0, 2);
  EXPECT_EQ(s.boundaries.frames, own.minima);
  for (size_t i = 1; i < s.boundaries.parity.size(); ++i)
    EXPECT_NE(s.boundaries.parity[i], s.boundaries.parity[i - 1]);
  ASSERT_FALSE(s.cycles.empty());
  for (const Cycle& c : s.cycles) {
    ASSERT_EQ(c.bounds.size(), 3u);
    EXPECT_NEAR(c.bounds[2] - c.bounds[0], 32, 1);
  }
}

TEST(Segment, ExtraShallowMinimaInsideAStepAreMerged) {
  const Motion m = synthetic_walk(200, 6.0);
  const std::vector<char> ch = default_phi_channels(m.skeleton);
  const Segmentation s = segment(m.values, m.fps(), ch, nullptr, 16 / 30.0, 2);
  const std::vector<int> all = find_minima(s.phi, 0.0);
  EXPECT_GT(all.size(), s.minima.size());  // the hesitation makes minima of its own
  for (size_t i = 1; i < s.minima.size(); ++i) EXPECT_GE(s.minima[i] - s.minima[i - 1], 0.6 * 16);
}

TEST(Segment, ShortClipGivesNoCycleAndNoException) {
  const Motion m = synthetic_walk(8, 0.0);
  const std::vector<char> ch = default_phi_channels(m.skeleton);
  const Segmentation s = segment(m.values, m.fps(), ch, nullptr, 0.0, 2);
  EXPECT_EQ(s.phi.size(), 8);
  EXPECT_TRUE(s.cycles.empty());
}

}  // namespace
}  // namespace restyle
