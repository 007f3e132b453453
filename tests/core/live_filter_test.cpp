// SPDX-License-Identifier: MIT
#include "restyle/core/live_filter.hpp"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "restyle/core/angles.hpp"
#include "restyle/core/segmentation.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"
#include "support/alloc_counter.hpp"

namespace restyle {
namespace {

constexpr double kFps = 30;
constexpr double kPi = 3.14159265358979323846;
constexpr std::int64_t kFrameUs = 33333;  // 1 / 30 s, as a capture clock would stamp it

// A stream of frames as the daemon feeds them: float channels and capture times.
struct Stream {
  int channels = 0;
  std::vector<float> values;  // frames x channels, row major
  std::vector<std::int64_t> time_us;

  int frames() const { return static_cast<int>(time_us.size()); }
  const float* frame(int i) const { return values.data() + static_cast<size_t>(i) * channels; }
  float* frame(int i) { return values.data() + static_cast<size_t>(i) * channels; }
  void push(const float* v, std::int64_t t) {
    values.insert(values.end(), v, v + channels);
    time_us.push_back(t);
  }
};

// Appends every frame of `m`, the first `gap_us` after the stream's last one
// (or at 0 for an empty stream), the others kFrameUs apart.
void append(Stream& s, const Motion& m, std::int64_t gap_us = kFrameUs) {
  s.channels = m.channel_count();
  std::int64_t t = s.time_us.empty() ? 0 : s.time_us.back() + gap_us;
  std::vector<float> f(static_cast<size_t>(s.channels));
  for (int i = 0; i < m.frame_count(); ++i, t += kFrameUs) {
    for (int c = 0; c < s.channels; ++c)
      f[static_cast<size_t>(c)] = static_cast<float>(m.values(i, c));
    s.push(f.data(), t);
  }
}

Stream stream_of(const Motion& m) {
  Stream s;
  append(s, m);
  return s;
}

// m at 30 fps with `hole` frames from `from` on left out: a gap in the
// timestamps while the performer moves on.
Stream stream_with_hole(const Motion& m, int from, int hole) {
  const Stream all = stream_of(m);
  Stream s;
  s.channels = all.channels;
  for (int i = 0; i < all.frames(); ++i)
    if (i < from || i >= from + hole) s.push(all.frame(i), all.time_us[static_cast<size_t>(i)]);
  return s;
}

struct Filtered {
  Stream out;
  std::vector<FrameResult> result;
  // Applied offset out - in of frame i, channel c.
  std::vector<float> offset;
  float off(int i, int c) const { return offset[static_cast<size_t>(i) * out.channels + c]; }
};

// Feeds `in` frame by frame; `before_frame(i, state)` may change settings
// between frames, as the control path does.
template <typename F>
Filtered run_stream(const LiveModel& model, SubjectState& state, const Stream& in, F before_frame) {
  Filtered r;
  r.out.channels = in.channels;
  r.out.values.assign(in.values.size(), 0.0f);
  r.out.time_us = in.time_us;
  r.offset.assign(in.values.size(), 0.0f);
  for (int i = 0; i < in.frames(); ++i) {
    before_frame(i, state);
    r.result.push_back(
        process(model, state, in.time_us[static_cast<size_t>(i)], in.frame(i), r.out.frame(i)));
    for (int c = 0; c < in.channels; ++c)
      r.offset[static_cast<size_t>(i) * in.channels + c] = r.out.frame(i)[c] - in.frame(i)[c];
  }
  return r;
}
Filtered run_stream(const LiveModel& model, SubjectState& state, const Stream& in) {
  return run_stream(model, state, in, [](int, SubjectState&) {});
}

Motion synth(const std::string& action, const std::string& style, double heading_deg,
             double start_phase, double duration_s, double tempo = 0, double noise_deg = 0,
             std::uint64_t seed = 1) {
  SynthOptions o;
  o.action = action;
  o.style = style_preset(style);
  if (tempo > 0) o.style.tempo = tempo;
  o.heading_deg = heading_deg;
  o.start_phase = start_phase;
  o.duration_s = duration_s;
  o.fps = kFps;
  o.noise_deg = noise_deg;
  o.seed = seed;
  return synthesize_gait(o);
}

// Largest |offset| of frame i over the channels.
float peak_offset(const Filtered& r, int i) {
  float p = 0;
  for (int c = 0; c < r.out.channels; ++c) p = std::max(p, std::fabs(r.off(i, c)));
  return p;
}
// Largest per-channel change of the applied offset from frame i - 1 to i.
float offset_step(const Filtered& r, int i) {
  float p = 0;
  for (int c = 0; c < r.out.channels; ++c)
    p = std::max(p, std::fabs(r.off(i, c) - (i > 0 ? r.off(i - 1, c) : 0.0f)));
  return p;
}
float max_offset_step(const Filtered& r, int from, int to) {
  float p = 0;
  for (int i = std::max(from, 1); i < to; ++i) p = std::max(p, offset_step(r, i));
  return p;
}

class LiveFilter : public ::testing::Test {
 protected:
  // Trains walk (normal -> elderly, normal -> active) and run (normal ->
  // elderly) on synthetic takes: 8 s walks / 4 s runs at 30 fps, headings 0
  // and 180, different start phases. Shared by every test (training is slow).
  static void SetUpTestSuite() {
    library_ = new StyleLibrary;
    library_->skeleton = bandai_like_skeleton();
    const TrainOptions opts;
    struct Take {
      double heading_deg, start_phase;
    };
    const Take takes[] = {{0, 0.0}, {180, 0.37}};
    auto train = [&](const std::string& action, double duration_s,
                     const std::vector<std::string>& styles) {
      std::vector<Motion> base_clips;
      for (const Take& t : takes)
        base_clips.push_back(synth(action, "normal", t.heading_deg, t.start_phase, duration_s));
      std::vector<const Motion*> base;
      for (const Motion& m : base_clips) base.push_back(&m);
      ActionModel a = build_action_model(action, "normal", base, opts);
      for (const std::string& style : styles) {
        std::vector<Motion> target_clips;
        for (const Take& t : takes)
          target_clips.push_back(
              synth(action, style, t.heading_deg, t.start_phase + 0.11, duration_s));
        std::vector<const Motion*> target;
        for (const Motion& m : target_clips) target.push_back(&m);
        a.offsets.push_back(train_offset(a, base, target, style, opts));
      }
      library_->actions.push_back(std::move(a));
    };
    train("walk", 8, {"elderly", "active"});
    train("run", 4, {"elderly"});
    model_ = new LiveModel(LiveModel::compile(*library_));
  }
  static void TearDownTestSuite() {
    delete model_;
    delete library_;
    model_ = nullptr;
    library_ = nullptr;
  }

  static const LiveModel& model() { return *model_; }
  // A new subject's state for `m` (the suite's model unless given), styled.
  static SubjectState fresh(const std::string& style = "elderly", const LiveModel* m = nullptr) {
    const LiveModel& for_model = m ? *m : *model_;
    SubjectState s = make_subject_state(for_model);
    EXPECT_TRUE(set_style(for_model, s, style, 1.0f, 0.0f));
    return s;
  }
  static int walk_action() { return model_->find_action("walk"); }
  static int run_action() { return model_->find_action("run"); }

  static StyleLibrary* library_;
  static LiveModel* model_;
};
StyleLibrary* LiveFilter::library_ = nullptr;
LiveModel* LiveFilter::model_ = nullptr;

// A library in code: Hips (6 channels), Spine and Head (3 rotations each),
// then `extra` joints of 3 rotations that are neither Φ channels nor moved
// by the style. Φ on every rotation of the first three, Γ on Spine and Head.
StyleLibrary library_with_extra_joints(int extra) {
  StyleLibrary lib;
  const auto add = [&lib](const std::string& name, int parent, std::vector<Channel> channels) {
    Joint j;
    j.name = name;
    j.parent = parent;
    j.offset = {0, parent < 0 ? 90.0 : 10.0, 0};
    j.first_channel = lib.skeleton.channel_count();
    j.channels = std::move(channels);
    lib.skeleton.joints.push_back(std::move(j));
  };
  const std::vector<Channel> rot = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  add("Hips", -1,
      {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kZrotation,
       Channel::kXrotation, Channel::kYrotation});
  add("Spine", 0, rot);
  add("Head", 1, rot);
  for (int k = 0; k < extra; ++k) add("Extra" + std::to_string(k), 0, rot);
  for (Joint& j : lib.skeleton.joints)
    j.has_end_site = j.name == "Head" || j.name.rfind("Extra", 0) == 0;
  const int channels = lib.skeleton.channel_count();
  ActionModel a;
  a.name = "walk";
  a.base_style = "normal";
  a.steps_per_cycle = 2;
  a.samples_per_step = 16;
  const int rows = a.cycle_samples();
  a.reference_cycle = MotionMatrix::Zero(rows, channels);
  for (int r = 0; r < rows; ++r)
    for (int c = 3; c < channels; ++c)
      a.reference_cycle(r, c) = 20 * std::sin(2 * kPi * r / rows + c);
  a.boundary_poses = a.reference_cycle.topRows(a.steps_per_cycle);
  a.channel_mean = Eigen::VectorXd::Zero(channels);
  a.channel_std = Eigen::VectorXd::Ones(channels);
  a.phi_channels.assign(static_cast<size_t>(channels), 0);
  for (int c = 3; c < 12; ++c) a.phi_channels[static_cast<size_t>(c)] = 1;
  a.step_period_s = 0.5;
  a.step_mean_s = 0.5;
  a.step_std_s = 0.05;
  StyleOffset o;
  o.from_style = "normal";
  o.to_style = "elderly";
  o.mask.assign(static_cast<size_t>(channels), 0);
  o.gamma = MotionMatrix::Zero(rows, channels);
  for (int c = 6; c < 12; ++c) {
    o.mask[static_cast<size_t>(c)] = 1;
    for (int r = 0; r < rows; ++r) o.gamma(r, c) = 5 * std::cos(2 * kPi * r / rows + c);
  }
  o.cutoff_harmonics = 4;
  o.base_cycles = 3;
  o.target_cycles = 3;
  o.target_step_s = 0.6;
  a.offsets.push_back(o);
  lib.actions.push_back(a);
  return lib;
}

// What the filter computes depends on the Φ and offset channels alone: a
// skeleton of 612 channels (above the 512 whose scratch lives on the stack,
// so its scratch is the state's, laid out apart) restyles its first twelve
// exactly as the 12-channel skeleton holding only them does, where the last
// chunk is narrow, and passes the other 600 through to the bit.
TEST(LiveFilterWide, AWideSkeletonRestylesItsMovedChannelsAsANarrowOneDoes) {
  const LiveModel narrow = LiveModel::compile(library_with_extra_joints(0));
  const LiveModel wide = LiveModel::compile(library_with_extra_joints(200));
  ASSERT_EQ(narrow.channels, 12);
  ASSERT_EQ(wide.channels, 612);
  ASSERT_EQ(narrow.phi_index, wide.phi_index);
  ASSERT_EQ(narrow.offset_index, wide.offset_index);
  ASSERT_FALSE(narrow.phi_chunks.back().wide);  // channel 11: the frame ends there
  ASSERT_TRUE(wide.phi_chunks.back().wide);
  SubjectState sn = make_subject_state(narrow), sw = make_subject_state(wide);
  ASSERT_TRUE(set_style(narrow, sn, "elderly", 1.0f, 0.0f));
  ASSERT_TRUE(set_style(wide, sw, "elderly", 1.0f, 0.0f));
  std::vector<float> in(612), out_w(612), out_n(12);
  int restyled = 0;
  for (int i = 0; i < 300; ++i) {
    const double r = 32.0 * i / 30.0;  // a 1-s cycle of 32 samples at 30 fps
    for (int c = 0; c < 612; ++c)
      in[static_cast<size_t>(c)] =
          c < 3 ? 0.0f
                : static_cast<float>(20 * std::sin(2 * kPi * r / 32 + c) + 0.1 * std::sin(i));
    const std::int64_t t = i * kFrameUs;
    const FrameResult rn = process(narrow, sn, t, in.data(), out_n.data());
    const FrameResult rw = process(wide, sw, t, in.data(), out_w.data());
    ASSERT_EQ(rn.status, rw.status) << "frame " << i;
    ASSERT_EQ(0, std::memcmp(out_n.data(), out_w.data(), sizeof(float) * 12)) << "frame " << i;
    ASSERT_EQ(0, std::memcmp(in.data() + 12, out_w.data() + 12, sizeof(float) * 600));
    restyled += rw.status == FrameStatus::kRestyled;
  }
  EXPECT_GT(restyled, 200);
}

TEST_F(LiveFilter, NoAllocationPerFrameAfterWarmUp) {
  const Stream clip = stream_of(synth("walk", "normal", 0, 0, 8));
  SubjectState state = fresh();
  std::vector<float> in(static_cast<size_t>(clip.channels)), out(in.size());
  const std::string styles[] = {"active", "elderly"};  // built before counting
  constexpr int kWarmUp = 50, kCounted = 10000;
  std::int64_t t = 0;
  int restyled = 0;
  auto step = [&](int i) {
    std::memcpy(in.data(), clip.frame(i % clip.frames()), sizeof(float) * in.size());
    if (i % 997 == 500)
      in[40] = std::numeric_limits<float>::quiet_NaN();  // a bad frame now and then
    prefetch_state(model(), state);  // what the daemon calls ahead of each frame
    const FrameResult r = process(model(), state, t, in.data(), out.data());
    restyled += r.status == FrameStatus::kRestyled ? 1 : 0;
    t += kFrameUs;  // time keeps running while the clip loops
  };
  for (int i = 0; i < kWarmUp; ++i) step(i);
  restyled = 0;
  {
    test::AllocationCounter allocs;
    // Eigen's own check (Pinocchio's idiom) asserts through eigen_assert, so
    // it only bites in builds without NDEBUG; the counting operator new is
    // the proof in every build type.
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(false);
#endif
    for (int i = kWarmUp; i < kWarmUp + kCounted; ++i) {
      // The control path's calls between frames must not allocate either.
      if (i % 1000 == 0) set_style(model(), state, styles[(i / 1000) % 2], 1.0f, 0.5f);
      if (i % 1500 == 0) state.bypass = !state.bypass;
      step(i);
    }
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(true);
#endif
    EXPECT_EQ(allocs.count(), 0) << "allocations in " << kCounted << " frames";
  }
  // The counted frames went through the real path, not only pass-through.
  EXPECT_GT(restyled, kCounted / 2);
  // The counter itself works.
  test::AllocationCounter allocs;
  std::vector<float> v(10);
  EXPECT_EQ(allocs.count(), 1);
}

TEST_F(LiveFilter, IsCausal) {
  const Motion a = synth("walk", "normal", 0, 0, 8);
  const Motion other = synth("walk", "elderly", 180, 0.6, 8, 0, 2.0, 7);
  const Stream sa = stream_of(a);
  SubjectState state_a = fresh();
  const Filtered ra = run_stream(model(), state_a, sa);
  for (int t : {0, 10, 45, 100, 170}) {
    Stream sb = sa;
    // B equals A up to frame t and is another motion after it.
    for (int i = t + 1; i < sb.frames(); ++i)
      for (int c = 0; c < sb.channels; ++c) sb.frame(i)[c] = static_cast<float>(other.values(i, c));
    SubjectState state_b = fresh();
    const Filtered rb = run_stream(model(), state_b, sb);
    EXPECT_EQ(0, std::memcmp(ra.out.values.data(), rb.out.values.data(),
                             sizeof(float) * static_cast<size_t>((t + 1) * sa.channels)))
        << "outputs up to frame " << t << " depend on later input";
    for (int i = 0; i <= t; ++i) {
      EXPECT_EQ(ra.result[i].action, rb.result[i].action) << i;
      EXPECT_EQ(ra.result[i].phase, rb.result[i].phase) << i;
    }
    // ... and the later input does matter.
    EXPECT_NE(0, std::memcmp(ra.out.frame(t + 1), rb.out.frame(t + 1),
                             sizeof(float) * static_cast<size_t>(sa.channels)));
  }
}

TEST_F(LiveFilter, FramesInEqualFramesOutAndBadFramesPassThrough) {
  const Stream good = stream_of(synth("walk", "normal", 0, 0.2, 8));
  const int C = good.channels;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  // The same stream with bad frames inserted after some good ones.
  struct Bad {
    int after;
    PassReason reason;
  };
  std::vector<Bad> bad;
  Stream mixed;
  mixed.channels = C;
  std::vector<int> good_index;  // index in `mixed` of good frame i
  std::vector<float> f(static_cast<size_t>(C));
  for (int i = 0; i < good.frames(); ++i) {
    good_index.push_back(mixed.frames());
    mixed.push(good.frame(i), good.time_us[i]);
    const float* next = good.frame(std::min(i + 1, good.frames() - 1));
    const std::int64_t t = good.time_us[i];
    std::memcpy(f.data(), good.frame(i), sizeof(float) * f.size());
    if (i == 60) {  // one NaN channel, between two good frames in time
      f[10] = nan;
      mixed.push(f.data(), t + kFrameUs / 2);
      bad.push_back({mixed.frames() - 1, PassReason::kBadValues});
    } else if (i == 90) {  // +Inf and -Inf
      f[50] = inf;
      f[51] = -inf;
      mixed.push(f.data(), t + kFrameUs / 2);
      bad.push_back({mixed.frames() - 1, PassReason::kBadValues});
    } else if (i == 120) {  // a repeated timestamp with a plausible pose
      mixed.push(next, t);
      bad.push_back({mixed.frames() - 1, PassReason::kTimeBackwards});
    } else if (i == 150) {  // a timestamp 20 ms back
      mixed.push(next, t - 20000);
      bad.push_back({mixed.frames() - 1, PassReason::kTimeBackwards});
    } else if (i == 180) {  // every channel NaN, then a NaN frame back in time
      std::fill(f.begin(), f.end(), nan);
      mixed.push(f.data(), t + kFrameUs / 2);
      bad.push_back({mixed.frames() - 1, PassReason::kBadValues});
      mixed.push(f.data(), t - kFrameUs);
      bad.push_back({mixed.frames() - 1, PassReason::kBadValues});
    }
  }

  // Every call writes every channel: the output buffer starts as a sentinel.
  SubjectState state = fresh();
  Stream out;
  out.channels = C;
  out.values.assign(mixed.values.size(), -12345.0f);
  std::vector<FrameResult> res;
  for (int i = 0; i < mixed.frames(); ++i)
    res.push_back(process(model(), state, mixed.time_us[i], mixed.frame(i), out.frame(i)));
  for (int i = 0; i < mixed.frames(); ++i)
    for (int c = 0; c < C; ++c)
      ASSERT_NE(out.frame(i)[c], -12345.0f) << "frame " << i << " ch " << c;

  for (const Bad& b : bad) {
    SCOPED_TRACE(b.after);
    EXPECT_EQ(res[b.after].status, FrameStatus::kPassThrough);
    EXPECT_EQ(res[b.after].reason, b.reason);
    // Bit for bit the input, NaN and Inf included.
    EXPECT_EQ(0, std::memcmp(out.frame(b.after), mixed.frame(b.after), sizeof(float) * C));
  }
  // No NaN or Inf anywhere but where a bad input frame was copied through.
  for (int i = 0; i < good.frames(); ++i)
    for (int c = 0; c < C; ++c) ASSERT_TRUE(std::isfinite(out.frame(good_index[i])[c]));

  // The bad frames did not touch the state: the good frames come out as in a
  // run that never saw them.
  SubjectState clean_state = fresh();
  const Filtered clean = run_stream(model(), clean_state, good);
  float worst = 0;
  for (int i = 0; i < good.frames(); ++i)
    for (int c = 0; c < C; ++c)
      worst = std::max(worst, std::fabs(out.frame(good_index[i])[c] - clean.out.frame(i)[c]));
  EXPECT_LE(worst, 1e-4f);
  for (int i = 0; i < good.frames(); ++i) {
    EXPECT_EQ(res[good_index[i]].action, clean.result[i].action) << i;
    EXPECT_EQ(res[good_index[i]].status, clean.result[i].status) << i;
  }
  EXPECT_GT(std::count_if(clean.result.begin(), clean.result.end(),
                          [](const FrameResult& r) { return r.status == FrameStatus::kRestyled; }),
            good.frames() / 2);
}

TEST_F(LiveFilter, BadFirstFrameLeavesNoTrace) {
  const Stream good = stream_of(synth("walk", "normal", 0, 0, 3));
  Stream mixed;
  mixed.channels = good.channels;
  std::vector<float> f(good.frame(0), good.frame(0) + good.channels);
  f[20] = std::numeric_limits<float>::quiet_NaN();
  mixed.push(f.data(), good.time_us[0] + 1000000);  // a NaN frame stamped in the future
  for (int i = 0; i < good.frames(); ++i) mixed.push(good.frame(i), good.time_us[i]);
  SubjectState s1 = fresh(), s2 = fresh();
  const Filtered a = run_stream(model(), s1, mixed);
  const Filtered b = run_stream(model(), s2, good);
  EXPECT_EQ(a.result[0].reason, PassReason::kBadValues);
  EXPECT_EQ(0, std::memcmp(a.out.frame(1), b.out.frame(0), sizeof(float) * b.out.values.size()));
}

TEST_F(LiveFilter, InPlaceEqualsSeparateBuffers) {
  const Stream good = stream_of(synth("walk", "normal", 0, 0, 3));
  SubjectState s1 = fresh(), s2 = fresh();
  const Filtered separate = run_stream(model(), s1, good);
  Stream inplace = good;
  for (int i = 0; i < inplace.frames(); ++i)
    process(model(), s2, inplace.time_us[i], inplace.frame(i), inplace.frame(i));
  EXPECT_EQ(0, std::memcmp(separate.out.values.data(), inplace.values.data(),
                           sizeof(float) * inplace.values.size()));
}

// The filter keeps state and does arithmetic on two subsets of the channels
// only (LiveModel::phi_index, offset_index); every other channel must come
// out as it went in, to the bit (a -0 included), and the offset must land on
// the channels the styles move.
TEST_F(LiveFilter, OnlyTheChannelsAStyleMovesChangeTheRestAreTheInputBitForBit) {
  const int C = model().channels;
  std::vector<char> moved(static_cast<size_t>(C), 0), phi(moved);
  for (int c : model().offset_index) moved[static_cast<size_t>(c)] = 1;
  for (int c : model().phi_index) phi[static_cast<size_t>(c)] = 1;
  ASSERT_GT(model().offset_index.size(), 0u);
  ASSERT_LT(model().offset_index.size(), static_cast<size_t>(C)) << "nothing would be left alone";
  // One that a wide chunk of the offset channels covers without adding to it
  // (the chunk's 16-byte write must give it back as it was).
  int free_channel = -1;
  for (const LiveModel::LaneChunk& k : model().offset_chunks) {
    const int c = k.channel + k.count;
    if (free_channel < 0 && k.wide && k.count < 4 && !moved[static_cast<size_t>(c)] &&
        !phi[static_cast<size_t>(c)])
      free_channel = c;
  }
  ASSERT_GE(free_channel, 0);
  Stream clip = stream_of(synth("walk", "normal", 0, 0, 6));
  // A -0 on an offset channel too, once the bypass (below) has set in: a
  // frame that passes through must not add a +0 to it either.
  const int bypass_from = clip.frames() * 2 / 3;
  for (int i = 0; i < clip.frames(); ++i) {
    clip.frame(i)[free_channel] = -0.0f;
    if (i >= bypass_from) clip.frame(i)[model().offset_index.back()] = -0.0f;
  }
  SubjectState s = fresh();
  std::vector<float> out(static_cast<size_t>(C));
  std::vector<int> changed(static_cast<size_t>(C), 0);
  int restyled = 0, passed = 0;
  for (int i = 0; i < clip.frames(); ++i) {
    if (i == bypass_from) s.bypass = true;  // the last third fades to pass-through
    const FrameResult r = process(model(), s, clip.time_us[i], clip.frame(i), out.data());
    restyled += r.status == FrameStatus::kRestyled;
    passed += r.status == FrameStatus::kPassThrough;
    for (int c = 0; c < C; ++c) {
      const bool same =
          std::memcmp(&out[static_cast<size_t>(c)], clip.frame(i) + c, sizeof(float)) == 0;
      // Outside the offset channels always, and everywhere on a frame that
      // says it passed through.
      if (!moved[static_cast<size_t>(c)] || r.status == FrameStatus::kPassThrough) {
        ASSERT_TRUE(same) << "channel " << c << " frame " << i;
      } else if (!same) {
        ++changed[static_cast<size_t>(c)];
      }
    }
  }
  EXPECT_GT(restyled, clip.frames() / 2);
  EXPECT_GT(passed, clip.frames() / 5) << "too few pass-through frames looked at";
  // Every channel the walk's elderly offset moves by more than a hundredth of
  // a degree changed.
  const ActionModel& walk = library_->actions[static_cast<size_t>(walk_action())];
  int checked = 0;
  for (const StyleOffset& o : walk.offsets) {
    if (o.to_style != "elderly") continue;
    for (int c = 0; c < C; ++c) {
      if (o.gamma.col(c).cwiseAbs().maxCoeff() <= 0.01) continue;
      ++checked;
      EXPECT_GT(changed[static_cast<size_t>(c)], 0) << "moved channel " << c << " never changed";
    }
  }
  EXPECT_GT(checked, 0);
}

// A state sized for another model (a caller's mistake) is neither read nor
// written: the frame passes through.
TEST_F(LiveFilter, AStateMadeForAnotherModelIsLeftAloneAndTheFramePassesThrough) {
  StyleLibrary other = *library_;
  for (ActionModel& a : other.actions) {
    const auto first = std::find(a.phi_channels.begin(), a.phi_channels.end(), 1);
    ASSERT_NE(first, a.phi_channels.end());
    *first = 0;  // one Φ channel fewer
  }
  const LiveModel smaller = LiveModel::compile(other);
  ASSERT_NE(smaller.phi_index.size(), model().phi_index.size());
  const Stream clip = stream_of(synth("walk", "normal", 0, 0, 2));
  for (int way = 0; way < 2; ++way) {
    const LiveModel& made_for = way == 0 ? smaller : model();
    const LiveModel& used = way == 0 ? model() : smaller;
    SubjectState s = make_subject_state(made_for);
    ASSERT_TRUE(set_style(made_for, s, "elderly", 1.0f, 0.0f));
    const std::vector<float> before = s.memory;
    std::vector<float> out(static_cast<size_t>(clip.channels));
    for (int i = 0; i < clip.frames(); ++i) {
      const FrameResult r = process(used, s, clip.time_us[i], clip.frame(i), out.data());
      ASSERT_EQ(r.status, FrameStatus::kPassThrough) << "frame " << i;
      ASSERT_EQ(0, std::memcmp(out.data(), clip.frame(i), sizeof(float) * out.size()));
    }
    EXPECT_EQ(s.memory, before);
    EXPECT_EQ(s.frames, 0);
  }
}

TEST_F(LiveFilter, RestylesNormalWalkTowardsElderly) {
  // The input walks away (heading 180) 20 % faster than the training takes;
  // the truth is the elderly gait at the same phase (same options, property
  // (a) of synth.hpp: the style difference is a function of the phase alone).
  const Motion in = synth("walk", "normal", 180, 0.15, 10, 1.2);
  const Motion truth = synth("walk", "elderly", 180, 0.15, 10, 1.2);
  const Stream s = stream_of(in);
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s);
  const ActionModel& walk_model = *library_->find_action("walk");
  const std::vector<char>& mask = walk_model.find_offset("elderly")->mask;
  GaitStyle input_style = style_preset("normal");
  input_style.tempo = 1.2;
  const int first_step = static_cast<int>(std::ceil(synth_cycle_s("walk", input_style) / 2 * kFps));
  double err = 0, base = 0;
  int n = 0, restyled = 0, walk_frames = 0;
  for (int i = first_step; i < s.frames(); ++i) {
    restyled += r.result[i].status == FrameStatus::kRestyled ? 1 : 0;
    walk_frames += r.result[i].action == walk_action() ? 1 : 0;
    for (int c = 0; c < s.channels; ++c) {
      if (!mask[static_cast<size_t>(c)]) continue;
      const double e = wrap_deg(static_cast<double>(r.out.frame(i)[c]) - truth.values(i, c));
      const double e0 = wrap_deg(in.values(i, c) - truth.values(i, c));
      err += e * e;
      base += e0 * e0;
      ++n;
    }
  }
  err = std::sqrt(err / n);
  base = std::sqrt(base / n);
  std::printf("[ restyle ] rms to elderly truth over masked channels: %.3f deg (input: %.3f deg)\n",
              err, base);
  // Measured (stop 26, offset_cutoff_hz 6): 0.37 deg; the untouched input is
  // 4.12 deg away.
  EXPECT_LT(err, 3.0);
  EXPECT_LT(err, 0.5 * base);
  EXPECT_EQ(restyled, s.frames() - first_step);
  EXPECT_EQ(walk_frames, s.frames() - first_step);
}

// Once the filter is sure of the walk, the offset goes on at the weight asked
// for on every frame. Before stop 26 the confidence, once at 1, fell back by
// a fade step on the next frame and climbed again on the one after (1, then
// 0.889 at 30 Hz): the offset shook at half the frame rate and, through the
// 6 Hz low-pass, came out 5.6 % short on every live restyle (the mean of 1
// and 0.889).
TEST_F(LiveFilter, ASettledWalkTakesTheWholeWeightOnEveryFrame) {
  const Stream s = stream_of(synth("walk", "normal", 0, 0, 10));
  SubjectState state = fresh("elderly");
  ASSERT_TRUE(set_style(model(), state, "elderly", 0.7f, 0));
  const Filtered r = run_stream(model(), state, s);
  const int settled = 30;  // past the style's 0.3 s crossfade from nothing
  int whole = 0;
  for (int i = settled; i < s.frames(); ++i) {
    EXPECT_EQ(r.result[i].status, FrameStatus::kRestyled) << i;
    EXPECT_EQ(r.result[i].weight, 0.7f) << i;
    whole += r.result[i].weight == 0.7f ? 1 : 0;
  }
  std::printf("[ weight ] %d of %d frames after the first second at the weight asked for\n", whole,
              s.frames() - settled);
}

// The low-pass table: every interval from about 1 ms to 1 s finds the cell
// whose filters were designed within 0.4 % of it, in order; outside, none.
TEST_F(LiveFilter, EveryIntervalFindsFiltersDesignedWithinAFractionOfAPercent) {
  const LiveModel& m = model();
  const double lo = std::ldexp(1.0, LiveModel::kCoefMinOctave);
  EXPECT_EQ(LiveModel::coef_cell(0.0), -1);
  EXPECT_EQ(LiveModel::coef_cell(-0.03), -1);
  EXPECT_EQ(LiveModel::coef_cell(std::nan("")), -1);
  EXPECT_EQ(LiveModel::coef_cell(lo * 0.999), -1);
  EXPECT_EQ(LiveModel::coef_cell(1.0), -1);
  EXPECT_EQ(LiveModel::coef_cell(lo), 0);
  const int cells = static_cast<int>(m.coef_table.size()) / LiveModel::kCoefPerCell;
  EXPECT_EQ(LiveModel::coef_cell(std::nextafter(1.0, 0.0)), cells - 1);
  int previous = -1;
  double worst_b0 = 0;
  for (double dt = lo; dt < 1.0; dt *= 1.0007) {
    const int k = LiveModel::coef_cell(dt);
    ASSERT_GE(k, previous) << dt;
    ASSERT_LT(k, cells);
    previous = k;
    // The cell's filters were designed for an interval within 0.4 % of this
    // one: each coefficient lies within what the designs from dt - 0.4 % to
    // dt + 0.4 % give (17 of them, so that an extremum inside counts).
    const double* row = m.coef_table.data() + static_cast<size_t>(k) * LiveModel::kCoefPerCell;
    const double hz[2] = {m.options.phi_smooth_hz, m.options.offset_cutoff_hz};
    for (int f = 0; f < 2; ++f) {
      const Biquad at = butter2_lowpass(hz[f], 1.0 / dt);
      double c_lo[5], c_hi[5];
      for (int q = 0; q <= 16; ++q) {
        const Biquad d = butter2_lowpass(hz[f], 1.0 / (dt * (0.996 + 0.0005 * q)));
        const double c[5] = {d.b[0], d.b[1], d.b[2], d.a[1], d.a[2]};
        for (int j = 0; j < 5; ++j) {
          c_lo[j] = q == 0 ? c[j] : std::min(c_lo[j], c[j]);
          c_hi[j] = q == 0 ? c[j] : std::max(c_hi[j], c[j]);
        }
      }
      for (int j = 0; j < 5; ++j) {
        const double v = row[5 * f + j], eps = 1e-9 * (1 + std::fabs(v));
        ASSERT_GE(v, c_lo[j] - eps) << "dt " << dt << " filter " << f << " c" << j;
        ASSERT_LE(v, c_hi[j] + eps) << "dt " << dt << " filter " << f << " c" << j;
      }
      worst_b0 = std::max(worst_b0, std::fabs(row[5 * f] - at.b[0]) / std::fabs(at.b[0]));
    }
  }
  std::printf("[ table   ] largest relative b0 error: %.5f\n", worst_b0);
  EXPECT_GT(worst_b0, 0.0) << "the cells cannot all be exact";
}

// A capture clock's jitter: intervals off by up to 0.5 % find low-pass
// coefficients in the model's table, each cell designed within 0.4 % of its
// intervals. The jitter itself moves the output (the phase tracker
// integrates the stamped intervals): measured 0.180 deg at most from the
// steady clock's (0.186 with stop 10's redesign past 1 %, 0.181 with a
// redesign every frame). A 25 % slower rate from halfway is followed: the
// rms to the elderly truth stays 0.48 deg.
TEST_F(LiveFilter, ClockJitterAndARateChangeRestyleAsTheSteadyClockWould) {
  const Motion in = synth("walk", "normal", 0, 0.3, 12, 1.0);
  const Stream steady = stream_of(in);
  Stream jittered = steady;
  std::uint64_t x = 12345;
  for (int i = 1; i < jittered.frames(); ++i) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    const double u = static_cast<double>(x >> 11) / 9007199254740992.0;  // [0, 1)
    jittered.time_us[static_cast<size_t>(i)] +=
        static_cast<std::int64_t>((2 * u - 1) * 0.005 * kFrameUs / 2);  // +-0.25 % each side
  }
  SubjectState a = fresh("elderly"), b = fresh("elderly");
  const Filtered r0 = run_stream(model(), a, steady);
  const Filtered r1 = run_stream(model(), b, jittered);
  float worst = 0;
  int restyled = 0;
  for (int i = 0; i < steady.frames(); ++i) {
    restyled += r1.result[static_cast<size_t>(i)].status == FrameStatus::kRestyled;
    for (int c = 0; c < steady.channels; ++c)
      worst = std::max(worst, std::fabs(r1.out.frame(i)[c] - r0.out.frame(i)[c]));
  }
  std::printf("[ jitter  ] largest difference from the steady clock: %.4f deg\n", worst);
  EXPECT_LT(worst, 0.25f);
  EXPECT_GT(restyled, steady.frames() * 3 / 4);

  // The same walk sampled 25 % slower from halfway: the stamps say so, and
  // the output must stay as close to the walk's elderly truth as before.
  const Motion truth = synth("walk", "elderly", 0, 0.3, 12, 1.0);
  Stream slower = steady;
  const int half = slower.frames() / 2;
  for (int i = half; i < slower.frames(); ++i)
    slower.time_us[static_cast<size_t>(i)] =
        slower.time_us[static_cast<size_t>(half)] + (i - half) * kFrameUs * 5 / 4;
  // Values: the motion at the stamped times, blended linearly from the
  // 30 fps clip.
  const auto sample = [&](const Motion& m, double t_s, int c) {
    const double f = t_s * kFps;
    const int k = std::min(static_cast<int>(f), m.frame_count() - 2);
    const double w = f - k;
    return (1 - w) * m.values(k, c) + w * m.values(k + 1, c);
  };
  int frames = 0;
  for (int i = 0; i < slower.frames(); ++i) {
    const double t_s = static_cast<double>(slower.time_us[static_cast<size_t>(i)]) * 1e-6;
    if (t_s * kFps >= in.frame_count() - 1) break;
    for (int c = 0; c < slower.channels; ++c)
      slower.frame(i)[c] = static_cast<float>(sample(in, t_s, c));
    frames = i + 1;
  }
  slower.values.resize(static_cast<size_t>(frames) * slower.channels);
  slower.time_us.resize(static_cast<size_t>(frames));
  SubjectState s = fresh("elderly");
  const Filtered r2 = run_stream(model(), s, slower);
  const std::vector<char>& mask = library_->find_action("walk")->find_offset("elderly")->mask;
  double err[2] = {0, 0}, base[2] = {0, 0};
  int n[2] = {0, 0};
  for (int i = 45; i < frames; ++i) {
    const int part = i < half + 45 ? 0 : 1;  // the second part after its settling
    if (part == 0 && i >= half) continue;
    const double t_s = static_cast<double>(slower.time_us[static_cast<size_t>(i)]) * 1e-6;
    for (int c = 0; c < slower.channels; ++c) {
      if (!mask[static_cast<size_t>(c)]) continue;
      const double e = wrap_deg(r2.out.frame(i)[c] - sample(truth, t_s, c));
      const double e0 = wrap_deg(slower.frame(i)[c] - sample(truth, t_s, c));
      err[part] += e * e;
      base[part] += e0 * e0;
      ++n[part];
    }
  }
  for (int p = 0; p < 2; ++p)
    err[p] = std::sqrt(err[p] / n[p]), base[p] = std::sqrt(base[p] / n[p]);
  std::printf(
      "[ jitter  ] rms to the elderly truth: %.3f deg at 30 fps, %.3f deg at 24 fps "
      "(input %.3f, %.3f)\n",
      err[0], err[1], base[0], base[1]);
  EXPECT_LT(err[1], 0.5 * base[1]);
  EXPECT_LT(err[1], 2 * err[0] + 0.2);
}

// Pose matching is due at about LiveOptions::match_hz (45): on the frame
// nearest 1/45 s after the last match. A 30 fps stream is matched on every
// frame, its output the same to the bit as with matching never skipped
// (match_hz 0), and so is one at 67.5 fps, the fastest that is, stamped in
// whole microseconds (steps of 14,814 and 14,815 us); a 72, 100, 120, 180
// or 240 fps one on every 2nd, 2nd, 3rd, 4th or 5th frame (the frame
// counts nearest 22.2 ms), and it restyles
// towards the truth as well as matching on every frame does.
TEST_F(LiveFilter, AFastStreamIsMatchedAtMatchHzAndRestylesAsWell) {
  ASSERT_EQ(model().options.match_hz, 45.0f);  // the cadences below are for 45 Hz
  LiveOptions every_frame_options;
  every_frame_options.match_hz = 0;
  const LiveModel every_frame = LiveModel::compile(*library_, every_frame_options);
  const Motion in = synth("walk", "normal", 0, 0.3, 12, 1.0);
  const Stream slow = stream_of(in);
  SubjectState a = fresh(), b = fresh("elderly", &every_frame);
  const Filtered ra = run_stream(model(), a, slow);
  const Filtered rb = run_stream(every_frame, b, slow);
  EXPECT_EQ(a.match_count, slow.frames());
  EXPECT_EQ(0, std::memcmp(ra.out.values.data(), rb.out.values.data(),
                           sizeof(float) * ra.out.values.size()));

  const Motion truth = synth("walk", "elderly", 0, 0.3, 12, 1.0);
  const std::vector<char>& mask = library_->find_action("walk")->find_offset("elderly")->mask;
  const auto walk = static_cast<size_t>(walk_action());
  struct Rate {
    double fps;
    int every;  // frames from one match to the next
  };
  for (const Rate rate :
       {Rate{67.5, 1}, Rate{72, 2}, Rate{100, 2}, Rate{120, 3}, Rate{180, 4}, Rate{240, 5}}) {
    const double fps = rate.fps;
    // The same walk and its elderly truth at `fps`, blended linearly from the
    // 30 fps clips (an angle the short way round).
    const auto sample = [&](const Motion& m, int i, int c) {
      const double x = i * kFps / fps;
      const int k = std::min(static_cast<int>(x), m.frame_count() - 2);
      const double w = x - k;
      const double from = m.values(k, c), step = m.values(k + 1, c) - from;
      return from + w * (model().angle_channels[static_cast<size_t>(c)] ? wrap_deg(step) : step);
    };
    Stream fast;
    fast.channels = slow.channels;
    const int frames = static_cast<int>((in.frame_count() - 1) * fps / kFps) + 1;
    for (int i = 0; i < frames; ++i) {
      fast.time_us.push_back(std::llround(i * 1e6 / fps));
      for (int c = 0; c < fast.channels; ++c)
        fast.values.push_back(static_cast<float>(sample(in, i, c)));
    }
    // Frames on which the walk's track took a measurement: its smoothed
    // match distance moves only then.
    const auto measured_frames = [&](const LiveModel& m, SubjectState& st, Filtered& r) {
      int measured = 0;
      double last = st.tracks[walk].match;
      r = run_stream(m, st, fast, [&](int, SubjectState& now) {
        if (now.tracks[walk].match != last) ++measured;
        last = now.tracks[walk].match;
      });
      return measured + (st.tracks[walk].match != last ? 1 : 0);
    };
    SubjectState fa = fresh(), fb = fresh("elderly", &every_frame);
    Filtered capped, uncapped;
    const int measured_capped = measured_frames(model(), fa, capped);
    const int measured_uncapped = measured_frames(every_frame, fb, uncapped);
    EXPECT_NEAR(static_cast<double>(fa.match_count), static_cast<double>(frames) / rate.every, 2.0)
        << fps;
    if (rate.every == 1) {
      EXPECT_EQ(fa.match_count, frames) << fps;
    }
    EXPECT_EQ(fb.match_count, frames);
    // The recognised action is measured on every due frame and only then.
    EXPECT_NEAR(measured_capped, static_cast<double>(frames) / rate.every, 0.02 * frames) << fps;
    EXPECT_GT(measured_uncapped, 0.98 * frames) << fps;

    double err[2] = {0, 0}, base = 0;
    int n = 0;
    for (int i = static_cast<int>(2 * fps); i < frames; ++i)  // after 2 s of settling
      for (int c = 0; c < fast.channels; ++c) {
        if (!mask[static_cast<size_t>(c)]) continue;
        const double t = sample(truth, i, c);
        const double e0 = wrap_deg(capped.out.frame(i)[c] - t);
        const double e1 = wrap_deg(uncapped.out.frame(i)[c] - t);
        const double e = wrap_deg(fast.frame(i)[c] - t);
        err[0] += e0 * e0;
        err[1] += e1 * e1;
        base += e * e;
        ++n;
      }
    for (double& e : err) e = std::sqrt(e / n);
    base = std::sqrt(base / n);
    std::printf(
        "[ match   ] %5.1f fps: %lld matches in %d frames (walk measured on %d); rms to the "
        "elderly truth %.3f deg (every frame: %.3f, input %.3f)\n",
        fps, static_cast<long long>(fa.match_count), frames, measured_capped, err[0], err[1], base);
    EXPECT_LT(err[0], 0.5 * base) << fps;
    EXPECT_LT(err[0], 1.1 * err[1] + 0.05) << fps;
  }
}

// Pose matching compares angles modulo a turn: a walk whose Φ channels read
// whole turns away from the training takes' (+360 on some, -720 on others,
// as an unwrapped stream can after spins) is matched, tracked and restyled
// as the walk itself. The channels near the reference take the wrap-free
// term and the shifted ones the wrapped term, both in one pose.
TEST_F(LiveFilter, PoseMatchingIgnoresWholeTurnsOnAnyChannel) {
  const Motion in = synth("walk", "normal", 0, 0.2, 8, 1.1);
  const Stream plain = stream_of(in);
  Stream turned = plain;
  const std::vector<int>& phi = model().phi_index;
  ASSERT_GE(phi.size(), 4u);
  int shifted = 0;
  for (size_t i = 0; i < phi.size(); ++i) {
    if (!model().angle_channels[static_cast<size_t>(phi[i])] || i % 4 == 0) continue;
    const float turns = i % 4 == 2 ? -720.0f : 360.0f;
    for (int f = 0; f < turned.frames(); ++f) turned.frame(f)[phi[i]] += turns;
    ++shifted;
  }
  ASSERT_GT(shifted, 0);
  SubjectState a = fresh(), b = fresh();
  const Filtered ra = run_stream(model(), a, plain);
  const Filtered rb = run_stream(model(), b, turned);
  int restyled = 0;
  float worst = 0;
  for (int f = 0; f < plain.frames(); ++f) {
    ASSERT_EQ(ra.result[f].status, rb.result[f].status) << f;
    ASSERT_EQ(ra.result[f].action, rb.result[f].action) << f;
    restyled += ra.result[f].status == FrameStatus::kRestyled ? 1 : 0;
    for (int c = 0; c < plain.channels; ++c)
      worst = std::max(worst, std::fabs(ra.off(f, c) - rb.off(f, c)));
  }
  EXPECT_GT(restyled, plain.frames() / 2);
  EXPECT_LT(worst, 1e-3f);  // the offsets' rounding on values 720 degrees larger
  EXPECT_NEAR(a.tracks[static_cast<size_t>(walk_action())].phase,
              b.tracks[static_cast<size_t>(walk_action())].phase, 1e-3);
}

// The wrap-free term of a channel near the reference's range is the wrapped
// term to the bit. The same walk, with some Φ channels moved by about their
// bound (LiveAction::phi_near) so that the pose crosses it back and forth,
// through the model as compiled and through a copy told that no channel is
// ever near (every term wrapped): every track's phase, rate and match
// distance, and every output value, are the same bits on every frame.
TEST_F(LiveFilter, WrapFreeTermsAreTheWrappedTermsBitForBitAcrossTheBound) {
  LiveModel wrapped = model();
  for (LiveAction& a : wrapped.actions) std::fill(a.phi_near.begin(), a.phi_near.end(), -1.0f);
  const LiveAction& walk = model().actions[static_cast<size_t>(walk_action())];
  const std::vector<int>& phi = model().phi_index;
  Stream s = stream_of(synth("walk", "normal", 0, 0.1, 8, 1.05));
  int near_frames = 0, far_frames = 0;
  int moved = 0;
  for (size_t i = 0; i < phi.size(); ++i) {
    // Channels the walk moves (a still one's bound is 179 and never crossed),
    // every other one, up and down in turn.
    if (walk.phi_near[i] < 0 || walk.phi_near[i] > 178.0f || moved++ % 2 != 0) continue;
    const float shift = (moved % 4 == 1 ? 1.0f : -1.0f) * walk.phi_near[i];
    for (int f = 0; f < s.frames(); ++f) {
      float& v = s.frame(f)[phi[i]];
      v += shift;
      (std::fabs(v - walk.phi_middle[i]) <= walk.phi_near[i] ? near_frames : far_frames) += 1;
    }
  }
  // Both sides of the bound are crossed many times.
  ASSERT_GT(near_frames, s.frames());
  ASSERT_GT(far_frames, s.frames());
  SubjectState a = fresh(), b = fresh("elderly", &wrapped);
  std::vector<float> out_a(static_cast<size_t>(s.channels)), out_b(out_a.size());
  for (int f = 0; f < s.frames(); ++f) {
    const FrameResult ra =
        process(model(), a, s.time_us[static_cast<size_t>(f)], s.frame(f), out_a.data());
    const FrameResult rb =
        process(wrapped, b, s.time_us[static_cast<size_t>(f)], s.frame(f), out_b.data());
    ASSERT_EQ(ra.status, rb.status) << f;
    ASSERT_EQ(0, std::memcmp(out_a.data(), out_b.data(), sizeof(float) * out_a.size())) << f;
    for (size_t k = 0; k < a.tracks.size(); ++k) {
      ASSERT_EQ(0, std::memcmp(&a.tracks[k].phase, &b.tracks[k].phase, sizeof(double))) << f;
      ASSERT_EQ(0, std::memcmp(&a.tracks[k].rate, &b.tracks[k].rate, sizeof(double))) << f;
      ASSERT_EQ(0, std::memcmp(&a.tracks[k].match, &b.tracks[k].match, sizeof(double))) << f;
    }
  }
}

TEST_F(LiveFilter, RecognisesWalkRunWalk) {
  // walk 6 s, run 4 s, walk 6 s, continuous time; each part starts at the
  // phase the previous one ended at, as a performer changing gait would.
  const Motion w1 = synth("walk", "normal", 0, 0, 6);
  const double p1 = synth_phase({}, w1.frame_count());
  SynthOptions ro;
  ro.action = "run";
  const Motion r1 = synth("run", "normal", 0, p1, 4);
  ro.start_phase = p1;
  const double p2 = synth_phase(ro, r1.frame_count());
  const Motion w2 = synth("walk", "normal", 0, p2, 6);
  Stream s;
  append(s, w1);
  append(s, r1);
  append(s, w2);
  const int switch1 = w1.frame_count(), switch2 = switch1 + r1.frame_count();
  const int margin = static_cast<int>(std::ceil(0.55 * kFps));
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s);
  int scored = 0, right = 0;
  for (int i = 0; i < s.frames(); ++i) {
    if (std::abs(i - switch1) <= margin || std::abs(i - switch2) <= margin) continue;
    const int truth = i >= switch1 && i < switch2 ? run_action() : walk_action();
    ++scored;
    right += r.result[i].action == truth ? 1 : 0;
  }
  const double share = static_cast<double>(right) / scored;
  // Measured: 410 of 410 frames (100 %).
  std::printf("[ actions ] right on %d of %d frames (%.1f %%)\n", right, scored, 100 * share);
  EXPECT_GE(share, 0.95);
}

// Steady-state per-frame change of the applied offset: the 95th percentile
// over frames [from, to).
float typical_step(const Filtered& r, int from, int to) {
  std::vector<float> v;
  for (int i = from; i < to; ++i) v.push_back(offset_step(r, i));
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(0.95 * (v.size() - 1))];
}

TEST_F(LiveFilter, StyleChangeCrossfades) {
  const Stream s = stream_of(synth("walk", "normal", 0, 0, 12));
  const int change = 5 * 30;
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s, [&](int i, SubjectState& st) {
    if (i == change) {
      ASSERT_TRUE(set_style(model(), st, "active", 1.0f, 0.5f));
    }
  });
  const float typical =
      std::max(typical_step(r, 30, change), typical_step(r, change + 45, s.frames()));
  const float during = max_offset_step(r, change, change + 30);
  // Measured (stop 26, offset_cutoff_hz 6): typical 2.10 deg per frame, 2.10
  // deg at most during the change.
  std::printf("[ style   ] typical per-frame offset change %.3f deg, during the change %.3f deg\n",
              typical, during);
  EXPECT_LT(during, 3 * typical);
  // Both styles ended up applied: the offset differs from the elderly one after.
  SubjectState elderly_state = fresh("elderly");
  const Filtered e = run_stream(model(), elderly_state, s);
  EXPECT_EQ(0, std::memcmp(e.out.values.data(), r.out.values.data(),
                           sizeof(float) * static_cast<size_t>(change * s.channels)));
  EXPECT_GT(peak_offset(r, change + 60), 1.0f);
}

// Share of the new style in the applied offset of frame i: the projection of
// offset - from onto to - from over every channel.
double crossfade_share(const Filtered& r, const Filtered& from, const Filtered& to, int i) {
  double num = 0, den = 0;
  for (int c = 0; c < r.out.channels; ++c) {
    const double d = to.off(i, c) - from.off(i, c);
    num += (r.off(i, c) - from.off(i, c)) * d;
    den += d * d;
  }
  return den > 0 ? num / den : 1.0;
}

// A second change while the first still crossfades goes on from the mix
// on screen: elderly -> active over 0.5 s, then back to elderly 8 frames (0.27 s) in.
// Before stop 26 the second change started from the whole of the style it
// interrupted (active), and the offset jumped by about half the difference
// between the two styles.
TEST_F(LiveFilter, AStyleChangeMidCrossfadeGoesOnFromTheMixOnScreen) {
  const Stream s = stream_of(synth("walk", "normal", 0, 0, 12));
  const int change = 5 * 30, again = change + 8;
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s, [&](int i, SubjectState& st) {
    if (i == change) {
      ASSERT_TRUE(set_style(model(), st, "active", 1.0f, 0.5f));
    }
    if (i == again) {
      ASSERT_TRUE(set_style(model(), st, "elderly", 1.0f, 0.5f));
    }
  });
  SubjectState elderly_state = fresh("elderly"), active_state = fresh("active");
  const Filtered e = run_stream(model(), elderly_state, s);
  const Filtered a = run_stream(model(), active_state, s);
  const float typical =
      std::max(typical_step(r, 30, change), typical_step(r, change + 60, s.frames()));
  const float during = max_offset_step(r, change, change + 45);
  // The share of active: up from 0, then back down to 0, never a jump.
  double largest_share_step = 0, peak_share = 0;
  for (int i = change; i < change + 45; ++i) {
    const double share = crossfade_share(r, e, a, i);
    largest_share_step =
        std::max(largest_share_step, std::fabs(share - crossfade_share(r, e, a, i - 1)));
    peak_share = std::max(peak_share, share);
  }
  std::printf(
      "[ style   ] changed back mid-crossfade: active's share at most %.2f, its largest step "
      "%.3f a frame; offset step %.3f deg at most (typical %.3f)\n",
      peak_share, largest_share_step, during, typical);
  EXPECT_LT(largest_share_step, 0.1);  // a 0.5 s ramp moves it 0.067 a frame at most
  EXPECT_LT(during, 1.5f * typical);
  EXPECT_GT(peak_share, 0.15);
  EXPECT_LT(peak_share, 0.6);
  // Back on elderly alone once the second ramp is over.
  for (int i = again + 30; i < s.frames(); ++i)
    ASSERT_NEAR(crossfade_share(r, e, a, i), 0.0, 1e-3) << i;
}

TEST_F(LiveFilter, StyleChangeTakesTheRampTime) {
  const Stream s = stream_of(synth("walk", "normal", 0, 0, 10));
  const int change = 5 * 30;
  const float ramp_s = 0.5f;
  SubjectState state = fresh("elderly"), e_state = fresh("elderly"), a_state = fresh("active");
  const Filtered r = run_stream(model(), state, s, [&](int i, SubjectState& st) {
    if (i == change) {
      ASSERT_TRUE(set_style(model(), st, "active", 1.0f, ramp_s));
    }
  });
  const Filtered e = run_stream(model(), e_state, s), a = run_stream(model(), a_state, s);
  int done = -1;  // frames after the change until the new style's share passes 0.95
  for (int k = 0; k < 60 && done < 0; ++k)
    if (crossfade_share(r, e, a, change + k) > 0.95) done = k;
  const double half = crossfade_share(r, e, a, change + static_cast<int>(ramp_s / 2 * kFps));
  std::printf("[ style   ] crossfade at 95 %% after %.2f s (ramp %.2f s), share at ramp/2 %.2f\n",
              done / kFps, ramp_s, half);
  ASSERT_GE(done, 0) << "the new style never took over";
  EXPECT_LT(done / kFps, ramp_s + 0.2);
  EXPECT_GE(done / kFps, 0.8 * ramp_s);
}

// First frame from `from` on whose result reports `status`, or -1.
int first_with_status(const Filtered& r, int from, int to, FrameStatus status) {
  for (int i = from; i < to; ++i)
    if (r.result[i].status == status) return i;
  return -1;
}

TEST_F(LiveFilter, BypassFades) {
  const Stream s = stream_of(synth("walk", "normal", 0, 0, 16));
  const int on = 4 * 30, off = 12 * 30;
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s, [&](int i, SubjectState& st) {
    if (i == on) st.bypass = true;
    if (i == off) st.bypass = false;
  });
  const float typical = typical_step(r, 30, on);
  const float at_on = max_offset_step(r, on, on + 30);
  const float at_off = max_offset_step(r, off, off + 30);
  const float fade_s = model().options.fade_s;
  // Frames until the offset is below 5 % of its level before the bypass.
  float before = 0;
  for (int i = on - 32; i < on; ++i) before = std::max(before, peak_offset(r, i));
  int decay = 0;
  while (on + decay < off && peak_offset(r, on + decay) > 0.05f * before) ++decay;
  const int pass = first_with_status(r, on, off, FrameStatus::kPassThrough);
  // Measured (stop 26, offset_cutoff_hz 6): typical step 2.10 deg; bypass on:
  // max step 2.30 deg, below 5 % after 9 frames; bypass off: max step 2.37
  // deg; kPassThrough first reported 15 frames into the bypass.
  std::printf(
      "[ bypass  ] typical step %.3f deg; bypass on: max step %.3f deg, offset below 5 %% after "
      "%d frames; bypass off: max step %.3f deg; pass-through reported %d frames after bypass\n",
      typical, at_on, decay, at_off, pass < 0 ? -1 : pass - on);
  // Fully bypassed well before the bypass ends: output == input.
  for (int i = on + 30; i < off; ++i)
    ASSERT_EQ(0, std::memcmp(r.out.frame(i), s.frame(i), sizeof(float) * s.channels)) << i;
  // And back on after it.
  EXPECT_GT(peak_offset(r, off + 30), 1.0f);
  std::string bugs;
  if (at_on >= 3 * typical || at_off >= 3 * typical ||
      decay < static_cast<int>(0.5 * fade_s * kFps))
    bugs +=
        "bypass is applied as a step (bypass_gain = 0 or 1 in process(), despite the comment "
        "'The bypass fades like every other change'); only the offset low-pass smooths "
        "it. ";
  if (pass < 0 || pass > on + 30)
    bugs +=
        "the offset low-pass decays geometrically and is never snapped to 0, so peak > 0 and "
        "frames are reported kRestyled/kNone, not kPassThrough/kBypass, for " +
        std::to_string(pass < 0 ? off - on : pass - on) +
        " frames although the output equals the input from frame +30 on. ";
  EXPECT_TRUE(bugs.empty()) << bugs;
  EXPECT_LT(at_on, 3 * typical);
  EXPECT_LT(at_off, 3 * typical);
  EXPECT_GE(decay, static_cast<int>(0.5 * fade_s * kFps));
  for (int i = on + 30; i < off; ++i) EXPECT_EQ(r.result[i].reason, PassReason::kBypass) << i;
}

TEST_F(LiveFilter, WeightZeroGivesInputAfterTheFade) {
  const Stream s = stream_of(synth("walk", "normal", 0, 0, 12));
  const int change = 3 * 30;
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s, [&](int i, SubjectState& st) {
    if (i == change) {
      ASSERT_TRUE(set_style(model(), st, "elderly", 0.0f, 0.5f));
    }
  });
  const float typical = typical_step(r, 30, change);
  const float during = max_offset_step(r, change, change + 30);
  EXPECT_LT(during, 3 * typical);
  // Still partly applied in the middle of the 0.5 s ramp.
  EXPECT_GT(peak_offset(r, change + 7), 1.0f);
  int exact = -1;
  for (int i = change; i < s.frames() && exact < 0; ++i)
    if (std::memcmp(r.out.frame(i), s.frame(i), sizeof(float) * s.channels) == 0) exact = i;
  const int pass = first_with_status(r, change, s.frames(), FrameStatus::kPassThrough);
  // Measured (stop 26, offset_cutoff_hz 6): max step 2.17 deg (typical 2.10);
  // output == input 20 frames after the change; kPassThrough first reported
  // after 20 frames.
  std::printf(
      "[ weight0 ] max step %.3f deg (typical %.3f); output == input %d frames after the change; "
      "pass-through reported after %d frames\n",
      during, typical, exact - change, pass < 0 ? -1 : pass - change);
  for (int i = change + 45; i < s.frames(); ++i)
    ASSERT_EQ(0, std::memcmp(r.out.frame(i), s.frame(i), sizeof(float) * s.channels)) << i;
  for (int i = change + 45; i < s.frames(); ++i)
    EXPECT_EQ(r.result[i].status, FrameStatus::kPassThrough) << i;
}

TEST_F(LiveFilter, GapRestartsTrackingAndFadesBackIn) {
  // 5 s of walking, then a 2 s hole in the timestamps while the performer
  // walks on, then 5 s more.
  const Motion m = synth("walk", "normal", 0, 0, 12);
  const int before = 5 * 30, hole = 2 * 30;
  const Stream s = stream_with_hole(m, before, hole);
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s);
  // A fresh subject that starts on the first frame after the gap.
  Stream after;
  after.channels = s.channels;
  for (int i = before; i < s.frames(); ++i) after.push(s.frame(i), s.time_us[i]);
  SubjectState fresh_state = fresh("elderly");
  const Filtered f0 = run_stream(model(), fresh_state, after);

  // The first frame after the gap starts like a fresh start: no larger offset.
  const float first_after = peak_offset(r, before), first_fresh = peak_offset(f0, 0);
  float steady = 0;
  for (int i = before - 32; i < before; ++i) steady = std::max(steady, peak_offset(r, i));
  // Frame-to-frame changes in the first second after the gap, with the offset
  // before the gap taken as 0 (tracking restarted), against the fresh start's.
  float jump_after = first_after, jump_fresh = first_fresh;
  for (int k = 1; k < 30; ++k) {
    jump_after = std::max(jump_after, offset_step(r, before + k));
    jump_fresh = std::max(jump_fresh, offset_step(f0, k));
  }
  float diff_later = 0;
  for (int k = 45; k < after.frames(); ++k)
    for (int c = 0; c < s.channels; ++c)
      diff_later = std::max(diff_later, std::fabs(r.off(before + k, c) - f0.off(k, c)));
  // Measured (stop 26, offset_cutoff_hz 6): 0 deg on the first frame after the
  // gap (fresh start 0, steady peak 19.66); max step in 1 s 2.82 (fresh 2.62);
  // identical to a fresh start (< 1e-4 deg) from 1.5 s after the gap on.
  std::printf(
      "[ gap     ] first offset after the gap %.3f deg (fresh start %.3f, steady peak %.3f); "
      "max step in 1 s %.3f (fresh %.3f); later difference to fresh %.4f deg\n",
      first_after, first_fresh, steady, jump_after, jump_fresh, diff_later);
  EXPECT_LT(first_after, 0.6f * steady) << "the offset must fade back in";
  EXPECT_LT(diff_later, 0.1f) << "tracking after the gap must match a fresh start";
  EXPECT_LT(jump_after, 0.5f * steady);
  EXPECT_LE(first_after, first_fresh * 1.05f + 0.05f);
  EXPECT_LE(jump_after, jump_fresh * 1.1f + 0.05f);
}

// After a gap the tracker starts again as a new subject's does: the same
// phase, rate, queued correction and boundaries on every frame after it.
// Before stop 26 the speed's low-pass and its last two values carried over
// the gap, and the frame after it always found a step boundary there (the
// reset frame's speed of 0 read as a minimum), pulling the phase towards a
// step start wherever the walk was.
TEST_F(LiveFilter, AfterAGapTheTrackerStartsAsANewSubjectsDoes) {
  const Motion m = synth("walk", "normal", 0, 0, 12);
  const int before = 5 * 30, hole = 2 * 30;
  const LiveModel& lm = model();
  SubjectState gapped = fresh("elderly"), fresh_state = fresh("elderly");
  std::vector<float> in(static_cast<size_t>(m.channel_count())), out(in.size());
  int compared = 0, boundaries = 0;
  for (int i = 0; i < m.frame_count(); ++i) {
    if (i >= before && i < before + hole) continue;
    for (int c = 0; c < m.channel_count(); ++c)
      in[static_cast<size_t>(c)] = static_cast<float>(m.values(i, c));
    process(lm, gapped, i * kFrameUs, in.data(), out.data());
    if (i < before) continue;
    process(lm, fresh_state, i * kFrameUs, in.data(), out.data());
    ASSERT_EQ(gapped.boundaries, fresh_state.boundaries) << "frame " << i;
    ASSERT_EQ(gapped.action, fresh_state.action) << "frame " << i;
    for (size_t a = 0; a < gapped.tracks.size(); ++a) {
      ASSERT_EQ(gapped.tracks[a].phase, fresh_state.tracks[a].phase) << "frame " << i;
      ASSERT_EQ(gapped.tracks[a].rate, fresh_state.tracks[a].rate) << "frame " << i;
      ASSERT_EQ(gapped.tracks[a].pending, fresh_state.tracks[a].pending) << "frame " << i;
    }
    ++compared;
    boundaries = gapped.boundaries;
  }
  std::printf(
      "[ gap     ] tracking the same as a new subject's on %d of %d frames after the gap "
      "(%d boundaries)\n",
      compared, m.frame_count() - before - hole, boundaries);
  EXPECT_GE(boundaries, 5);  // the steps of the 5 s after the gap are found (9 measured)
}

// After a gap the style comes back over the fade time, as for a new subject,
// whatever ramp the last change of style asked for (before stop 26 it came
// back over that ramp: 2 s here).
TEST_F(LiveFilter, AfterAGapTheStyleComesBackAsForANewSubject) {
  const Motion m = synth("walk", "normal", 0, 0, 10);
  const int before = 5 * 30, hole = 30;
  const Stream s = stream_with_hole(m, before, hole);
  const auto run = [&](float ramp_s) {
    SubjectState st = fresh("elderly");
    return run_stream(model(), st, s, [&](int i, SubjectState& state) {
      if (i == 30) {
        ASSERT_TRUE(set_style(model(), state, "active", 1.0f, ramp_s));
      }
    });
  };
  const Filtered slow = run(2.0f), quick = run(0.0f);
  int differ_before = 0;
  for (int i = 30; i < before; ++i)
    differ_before +=
        std::memcmp(slow.out.frame(i), quick.out.frame(i), sizeof(float) * s.channels) != 0;
  EXPECT_GT(differ_before, 30);  // the 2 s ramp did run before the gap
  for (int i = before; i < s.frames(); ++i)
    ASSERT_EQ(0, std::memcmp(slow.out.frame(i), quick.out.frame(i), sizeof(float) * s.channels))
        << "frame " << i - before << " after the gap";
}

TEST_F(LiveFilter, StopsCyclingConvergesToInput) {
  const Motion w = synth("walk", "normal", 0, 0, 6);
  Stream s = stream_of(w);
  const int stop = s.frames();
  std::vector<float> last(s.frame(stop - 1), s.frame(stop - 1) + s.channels);
  for (int k = 0; k < 2 * 30; ++k) s.push(last.data(), s.time_us.back() + kFrameUs);
  SubjectState state = fresh("elderly");
  const Filtered r = run_stream(model(), state, s);
  int settled = -1;  // first frame from which the offset stays below 0.1 deg
  for (int i = s.frames() - 1; i >= stop && peak_offset(r, i) < 0.1f; --i) settled = i;
  // Measured (offset_cutoff_hz 6): 0.97 s.
  std::printf("[ stop    ] offset < 0.1 deg from %.2f s after stopping\n",
              settled < 0 ? -1.0 : (settled - stop) / kFps);
  ASSERT_GE(settled, 0) << "the offset never settled below 0.1 deg";
  EXPECT_LE(settled - stop, static_cast<int>(1.5 * kFps));
  EXPECT_GT(peak_offset(r, stop - 1), 1.0f) << "the walk was restyled before stopping";
}

}  // namespace
}  // namespace restyle
