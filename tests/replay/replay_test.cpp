// SPDX-License-Identifier: MIT
// restyle-replay over real sockets on loopback: play -> restyled -> record for
// two subjects at once (equal to `restyle apply --mode live`), native
// recordings replayed field for field, the capture-time schedule, loops,
// recording limits and gaps. Every wait is bounded (poll timeouts or a
// deadline); no assertion depends on how fast anything runs.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <zmq.hpp>

#include "restyle/core/resample.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"
#include "restyle/daemon/daemon.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/player.hpp"
#include "restyle/replay/recorder.hpp"
#include "restyle/replay/syncer.hpp"
#include "restyle/tools/live_apply.hpp"
#include "support/test_support.hpp"

namespace restyle {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

constexpr std::int64_t kStartUs = 1700000000000000;

// A library trained in the test from the synthetic walker: walk, normal ->
// elderly (as tests/tools/cli_test.cpp trains it through the CLI).
StyleLibrary train_library() {
  SynthOptions b1;
  b1.style = style_preset("normal");
  SynthOptions b2 = b1;
  b2.heading_deg = 180;
  b2.start_phase = 0.4;
  SynthOptions t1;
  t1.style = style_preset("elderly");
  t1.start_phase = 0.2;
  const Motion mb1 = synthesize_gait(b1), mb2 = synthesize_gait(b2), mt1 = synthesize_gait(t1);
  const TrainOptions o;
  StyleLibrary lib;
  lib.skeleton = mb1.skeleton;
  lib.actions.push_back(build_action_model("walk", "normal", {&mb1, &mb2}, o));
  lib.actions.back().offsets.push_back(
      train_offset(lib.actions.back(), {&mb1, &mb2}, {&mt1}, "elderly", o));
  return lib;
}

std::string write_clip(const std::string& path, const SynthOptions& o) {
  io::write_bvh(path, synthesize_gait(o));
  return path;
}

bool wait_until(const std::function<bool()>& done, std::chrono::milliseconds timeout,
                const std::function<void()>& each = {}) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    if (done()) return true;
    if (each) each();
    std::this_thread::sleep_for(10ms);
  }
  return done();
}

std::string hierarchy(const Motion& m) {
  const std::string text = io::format_bvh(m);
  return text.substr(0, text.find("MOTION"));
}

// A recorder on its own thread.
struct RecorderThread {
  explicit RecorderThread(replay::RecordOptions o,
                          std::function<void(const std::string&)> status = {})
      : recorder(std::move(o)) {
    if (status) recorder.set_status(std::move(status));
    thread = std::thread([this] {
      try {
        summary = recorder.run(stop);
      } catch (const std::exception& e) {
        error = e.what();
      }
      done = true;
    });
  }
  ~RecorderThread() {
    stop = 1;
    if (thread.joinable()) thread.join();
  }
  // True when it ended by itself within `timeout`; stops it otherwise.
  bool finish(std::chrono::milliseconds timeout = 20s) {
    const bool ended = wait_until([&] { return done.load(); }, timeout);
    stop = 1;
    thread.join();
    return ended;
  }
  replay::Recorder recorder;
  volatile std::sig_atomic_t stop = 0;
  std::atomic<bool> done{false};
  replay::RecordSummary summary;
  std::string error;
  std::thread thread;
};

struct DaemonThread {
  explicit DaemonThread(const daemon::DaemonConfig& c) : d(c) {
    thread = std::thread([this] { d.run(stop); });
  }
  ~DaemonThread() {
    stop = 1;
    thread.join();
  }
  daemon::Daemon d;
  volatile std::sig_atomic_t stop = 0;
  std::thread thread;
};

struct Message {
  std::string topic, payload;
};

// A raw subscriber that keeps everything.
class Tap {
 public:
  explicit Tap(const std::string& endpoint) {
    sub_.set(zmq::sockopt::linger, 0);
    sub_.set(zmq::sockopt::rcvhwm, 0);  // no limit: nothing is dropped on our side
    sub_.set(zmq::sockopt::subscribe, "");
    sub_.connect(endpoint);
  }
  // Receives until an end of stream has come for `subjects` of them (or 10 s).
  void until_eos(std::size_t subjects) {
    const auto deadline = Clock::now() + 10s;
    while (eos_count() < subjects && Clock::now() < deadline) poll(100ms);
  }
  bool poll(std::chrono::milliseconds timeout) {
    zmq::pollitem_t item{sub_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, timeout) <= 0) return false;
    zmq::message_t t, p;
    while (io::recv_envelope(sub_, t, p) == 2) got.push_back({t.to_string(), p.to_string()});
    return true;
  }
  std::size_t eos_count() const {
    std::size_t n = 0;
    for (const Message& m : got) n += m.topic.rfind("eos/", 0) == 0;
    return n;
  }
  std::vector<std::string> payloads(const std::string& topic) const {
    std::vector<std::string> out;
    for (const Message& m : got)
      if (m.topic == topic) out.push_back(m.payload);
    return out;
  }
  std::vector<v1::Frame> frames(const std::string& subject) const {
    std::vector<v1::Frame> out;
    for (const std::string& p : payloads(io::frame_topic(subject))) {
      out.emplace_back();
      EXPECT_TRUE(out.back().ParseFromString(p));
    }
    return out;
  }
  std::vector<Message> got;

 private:
  zmq::context_t context_{1};
  zmq::socket_t sub_{context_, zmq::socket_type::sub};
};

replay::PlayOptions play_options(std::vector<std::string> files) {
  replay::PlayOptions o;
  o.files = std::move(files);
  o.pub_endpoint = "tcp://127.0.0.1:*";
  o.speed = 0;
  return o;
}

// play_options for a 1-s synthetic walk (30 fps), written to `path`, in a loop.
replay::PlayOptions looping_walk(const std::string& path) {
  SynthOptions a;
  a.duration_s = 1;
  replay::PlayOptions o = play_options({write_clip(path, a)});
  o.loop = true;
  return o;
}

replay::RecordOptions record_options(const std::string& endpoint, const std::string& out,
                                     std::vector<std::string> subjects,
                                     replay::RecordFormat format = replay::RecordFormat::kBvh) {
  replay::RecordOptions o;
  o.sub_endpoint = endpoint;
  o.output = out;
  o.subjects = std::move(subjects);
  o.format = format;
  return o;
}

const volatile std::sig_atomic_t kNever = 0;

// The names in a folder, sorted.
std::vector<std::string> names_in(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// ---------------------------------------------------------------------------

class ReplayThroughDaemon : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(test::temp_dir("replay"));
    library_ = new StyleLibrary(train_library());
    io::save_library(*dir_ + "/lib.rslib", *library_);
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete library_;
  }
  static std::string* dir_;
  static StyleLibrary* library_;
};
std::string* ReplayThroughDaemon::dir_ = nullptr;
StyleLibrary* ReplayThroughDaemon::library_ = nullptr;

// The acceptance test: two subjects at once, replay -> restyled -> record on
// loopback TCP, each recorded BVH equal to `restyle apply --mode live` on the
// same input at the same rate (20 Hz), with the input's frame count and
// hierarchy; and the daemon's output recorded natively, replayed, is the same
// stream field for field.
TEST_F(ReplayThroughDaemon, TwoSubjectsRecordedEqualLiveApply) {
  const std::string& dir = *dir_;
  SynthOptions a;  // already at 20 Hz: resampling is the identity
  a.fps = 20;
  a.duration_s = 8;
  a.start_phase = 0.1;
  SynthOptions b;  // 30 Hz: resampled to 20 Hz on the way out
  b.duration_s = 7;
  b.heading_deg = 180;
  b.start_phase = 0.3;
  b.style.tempo = 1.1;
  const std::string alice = write_clip(dir + "/alice.bvh", a);
  const std::string bob = write_clip(dir + "/bob.bvh", b);

  replay::Player player(play_options({alice, bob}));
  ASSERT_EQ(player.subjects(), (std::vector<std::string>{"alice", "bob"}));
  daemon::DaemonConfig dc;
  dc.model_path = dir + "/lib.rslib";
  dc.sub_endpoints = {player.endpoint()};
  dc.pub_endpoint = "tcp://127.0.0.1:*";
  dc.control_endpoint = "tcp://127.0.0.1:*";
  dc.style = "elderly";
  DaemonThread daemon(dc);
  Tap tap(daemon.d.pub_endpoint());
  RecorderThread bvh(record_options(daemon.d.pub_endpoint(), dir + "/rec/", {"alice", "bob"}));
  RecorderThread native(record_options(daemon.d.pub_endpoint(), dir + "/native/", {"alice", "bob"},
                                       replay::RecordFormat::kNative));
  // Slow joiners: announce until both recorders hold both skeletons, which
  // proves their subscriptions are in place at the daemon.
  ASSERT_TRUE(wait_until(
      [&] { return bvh.recorder.subjects_ready() == 2 && native.recorder.subjects_ready() == 2; },
      10s, [&] { player.announce(); }));

  const replay::PlaySummary played = player.run(kNever);
  EXPECT_FALSE(played.interrupted);
  ASSERT_TRUE(bvh.finish()) << "the BVH recorder did not stop at the end of stream";
  ASSERT_TRUE(native.finish()) << "the native recorder did not stop at the end of stream";
  ASSERT_EQ(bvh.error, "");
  ASSERT_EQ(native.error, "");
  EXPECT_EQ(bvh.summary.stopped_by, "end of stream");
  tap.until_eos(2);

  for (const std::string& name : {std::string("alice"), std::string("bob")}) {
    SCOPED_TRACE(name);
    const Motion in = resample(io::read_bvh(dir + "/" + name + ".bvh"), 1.0 / 20);
    const Motion live = io::parse_bvh(
        io::format_bvh(tools::restyle_live(*library_, in, {{"elderly", 1.0}}, "")), "live");
    const Motion rec = io::read_bvh(dir + "/rec/" + name + ".bvh");
    ASSERT_EQ(rec.frame_count(), in.frame_count());
    EXPECT_EQ(rec.frame_time_s, in.frame_time_s);
    EXPECT_EQ(hierarchy(rec), hierarchy(in));
    ASSERT_EQ(rec.channel_count(), live.channel_count());
    // The stream carries float32 and restyle_live adds the filter's float
    // offset to the double input, so the two may differ by one float32 step
    // of the value, plus the BVH text's 6 decimals on each side.
    double worst = 0;
    int over = 0;
    for (int t = 0; t < rec.frame_count(); ++t)
      for (int c = 0; c < rec.channel_count(); ++c) {
        const double d = std::fabs(rec.values(t, c) - live.values(t, c));
        const double tol = 1.01e-6 + 1.2e-7 * std::fabs(live.values(t, c));
        worst = std::max(worst, d);
        if (d > tol && ++over <= 5)
          ADD_FAILURE() << "frame " << t << " channel " << c << ": recorded " << rec.values(t, c)
                        << ", restyle_live " << live.values(t, c);
      }
    EXPECT_EQ(over, 0) << "largest difference " << worst;
    // And the restyle did something: the filter moved some channel by more
    // than a degree.
    EXPECT_GT((live.values - in.values).cwiseAbs().maxCoeff(), 1.0);

    // The native recording of the daemon's output is the stream as the tap
    // saw it, byte for byte ...
    const io::Recording recording = io::read_recording(dir + "/native/" + name + ".rsrec");
    std::vector<std::string> recorded_frames;
    for (const io::RecordedMessage& m : recording.messages)
      if (m.kind == io::RecordKind::kFrame) recorded_frames.push_back(m.payload);
    EXPECT_EQ(recorded_frames, tap.payloads(io::frame_topic(name)));
    std::size_t restyled = 0;
    for (const v1::Frame& f : tap.frames(name)) {
      restyled += f.status() == v1::FRAME_STATUS_RESTYLED;
      EXPECT_EQ(f.style(), "elderly");
    }
    EXPECT_GT(restyled, recorded_frames.size() / 2);
  }

  // ... and played back it reproduces that stream field for field: the same
  // frames (the daemon's fields included) and the same end of stream.
  replay::PlayOptions again =
      play_options({dir + "/native/alice.rsrec", dir + "/native/bob.rsrec"});
  replay::Player replayer(again);
  EXPECT_EQ(replayer.subjects(), (std::vector<std::string>{"alice", "bob"}));
  Tap tap2(replayer.endpoint());
  (void)replayer.run(kNever);
  tap2.until_eos(2);
  for (const std::string& name : {std::string("alice"), std::string("bob")}) {
    EXPECT_EQ(tap2.payloads(io::frame_topic(name)), tap.payloads(io::frame_topic(name))) << name;
    EXPECT_EQ(tap2.payloads(io::eos_topic(name)), tap.payloads(io::eos_topic(name))) << name;
  }
}

// A native recording made straight from a player: replayed, every message is
// the original's, byte for byte (frames, skeleton, end of stream).
TEST_F(ReplayThroughDaemon, NativeRecordingReplaysTheStreamByteForByte) {
  const std::string& dir = *dir_;
  SynthOptions a;
  a.duration_s = 2;
  a.noise_deg = 0.5;
  const std::string clip = write_clip(dir + "/carol.bvh", a);
  replay::PlayOptions o = play_options({clip});
  o.wait_subscribers = 2;  // the recorder and the tap
  o.start_time_us = kStartUs;
  replay::Player player(o);
  Tap tap(player.endpoint());
  RecorderThread rec(
      record_options(player.endpoint(), dir + "/carol.rsrec", {}, replay::RecordFormat::kNative));
  (void)player.run(kNever);
  ASSERT_TRUE(rec.finish());
  ASSERT_EQ(rec.error, "");
  tap.until_eos(1);

  replay::Player replayer(play_options({dir + "/carol.rsrec"}));
  Tap tap2(replayer.endpoint());
  (void)replayer.run(kNever);
  tap2.until_eos(1);
  const auto frames = tap.payloads("frame/carol");
  ASSERT_EQ(frames.size(), static_cast<std::size_t>(resampled_frame_count(60, 1.0 / 30, 0.05)));
  EXPECT_EQ(tap2.payloads("frame/carol"), frames);
  EXPECT_EQ(tap2.payloads("eos/carol"), tap.payloads("eos/carol"));
  // Skeleton announcements are repeated, but they are all the original's bytes.
  const auto skeletons = tap.payloads("skeleton/carol");
  ASSERT_FALSE(skeletons.empty());
  for (const std::string& s : tap2.payloads("skeleton/carol")) EXPECT_EQ(s, skeletons.front());
  // The recording knows every field; check a few through a decode.
  v1::Frame f;
  ASSERT_TRUE(f.ParseFromString(frames[7]));
  EXPECT_EQ(f.capture_time_us(), kStartUs + 7 * 50000);
  EXPECT_EQ(f.frame_number(), 7u);

  // Under another name the payloads carry the new subject.
  replay::PlayOptions renamed = play_options({dir + "/carol.rsrec"});
  renamed.subjects = {"dave"};
  replay::Player p3(renamed);
  Tap tap3(p3.endpoint());
  (void)p3.run(kNever);
  tap3.until_eos(1);
  const auto dave = tap3.frames("dave");
  ASSERT_EQ(dave.size(), frames.size());
  EXPECT_EQ(dave[7].subject(), "dave");
  EXPECT_EQ(dave[7].capture_time_us(), f.capture_time_us());
}

// ---------------------------------------------------------------------------
// The schedule: capture times are start + k·dt exactly, whatever the pacing.

void expect_schedule(const std::vector<v1::Frame>& frames, double dt_s, std::size_t count) {
  ASSERT_EQ(frames.size(), count);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    EXPECT_EQ(frames[k].frame_number(), k);
    ASSERT_EQ(frames[k].capture_time_us(),
              kStartUs + std::llround(static_cast<double>(k) * dt_s * 1e6))
        << "frame " << k;
  }
}

TEST(ReplayPacing, CaptureTimesAreStartPlusKTimesDt) {
  const std::string dir = test::temp_dir("pacing");
  SynthOptions a;
  a.duration_s = 3;  // 90 frames at 30 Hz
  const std::string clip = write_clip(dir + "/erin.bvh", a);
  const double file_dt = io::read_bvh(clip).frame_time_s;
  struct Case {
    double rate_hz, speed, dt_s;
    std::size_t frames;
  };
  const auto at = [&](double hz) {
    return static_cast<std::size_t>(resampled_frame_count(90, file_dt, 1.0 / hz));
  };
  ASSERT_EQ(at(20), 60u);  // 2.967 s: 0 .. 2.95 s
  for (const Case& c : {Case{20, 0, 0.05, 60}, Case{0, 0, file_dt, 90}, Case{20, 8, 0.05, 60},
                        Case{50, 0, 0.02, at(50)}}) {
    SCOPED_TRACE("rate " + std::to_string(c.rate_hz) + " speed " + std::to_string(c.speed));
    replay::PlayOptions o = play_options({clip});
    o.rate_hz = c.rate_hz;
    o.speed = c.speed;
    o.start_time_us = kStartUs;
    replay::Player player(o);
    Tap tap(player.endpoint());
    const replay::PlaySummary sum = player.run(kNever);
    tap.until_eos(1);
    expect_schedule(tap.frames("erin"), c.dt_s, c.frames);
    EXPECT_EQ(sum.frames_sent, c.frames);
    // Paced runs measure every frame's lateness (its value is the benchmark's business).
    EXPECT_EQ(sum.lateness_us.size(), c.speed > 0 ? c.frames : 0u);
    v1::EndOfStream eos;
    ASSERT_EQ(tap.payloads("eos/erin").size(), 1u);
    ASSERT_TRUE(eos.ParseFromString(tap.payloads("eos/erin")[0]));
    EXPECT_EQ(eos.last_frame_number(), c.frames - 1);
    // The skeleton came before the first frame, with the rate played.
    ASSERT_FALSE(tap.got.empty());
    EXPECT_EQ(tap.got.front().topic, "skeleton/erin");
    v1::SkeletonUpdate u;
    ASSERT_TRUE(u.ParseFromString(tap.got.front().payload));
    EXPECT_DOUBLE_EQ(u.nominal_frame_rate_hz(), 1.0 / c.dt_s);
  }
}

// Two files at different rates share one timeline: merged in time order.
TEST(ReplayPacing, SeveralFilesInterleaveOnOneTimeline) {
  const std::string dir = test::temp_dir("pacing2");
  SynthOptions a;
  a.duration_s = 1;
  a.fps = 20;
  SynthOptions b = a;
  b.fps = 50;
  const std::string fa = write_clip(dir + "/a.bvh", a), fb = write_clip(dir + "/b.bvh", b);
  replay::PlayOptions o = play_options({fa, fb});
  o.rate_hz = 0;
  o.start_time_us = kStartUs;
  replay::Player player(o);
  Tap tap(player.endpoint());
  (void)player.run(kNever);
  tap.until_eos(2);
  expect_schedule(tap.frames("a"), 0.05, 20);  // 1 s at 20 Hz: 20 frames, 0 .. 0.95 s
  expect_schedule(tap.frames("b"), 0.02, 50);
  std::int64_t last = 0;
  for (const Message& m : tap.got) {
    if (m.topic.rfind("frame/", 0) != 0) continue;
    v1::Frame f;
    ASSERT_TRUE(f.ParseFromString(m.payload));
    EXPECT_GE(f.capture_time_us(), last) << "frames left out of time order";
    last = f.capture_time_us();
  }
}

TEST(ReplayPacing, LoopKeepsTimeAndFrameNumbersIncreasing) {
  const std::string dir = test::temp_dir("loop");
  SynthOptions a;
  a.duration_s = 1;
  a.fps = 20;  // 20 frames
  const std::string clip = write_clip(dir + "/fay.bvh", a);
  const Motion m = io::read_bvh(clip);
  replay::PlayOptions o = play_options({clip});
  o.loop = true;
  o.start_time_us = kStartUs;
  replay::Player player(o);
  Tap tap(player.endpoint());
  volatile std::sig_atomic_t stop = 0;
  const replay::PlaySummary sum =
      player.run(stop, [&](const replay::PlayProgress& p) { stop = p.frames_sent >= 70; });
  EXPECT_TRUE(sum.interrupted);
  tap.until_eos(1);
  const std::vector<v1::Frame> frames = tap.frames("fay");
  ASSERT_EQ(frames.size(), 70u);
  expect_schedule(frames, 0.05, 70);
  for (std::size_t k = 0; k < frames.size(); ++k)
    for (int c = 0; c < m.channel_count(); ++c)
      ASSERT_EQ(frames[k].channels(c), static_cast<float>(m.values(static_cast<int>(k % 20), c)))
          << "frame " << k;
  v1::EndOfStream eos;
  ASSERT_TRUE(eos.ParseFromString(tap.payloads("eos/fay").at(0)));
  EXPECT_EQ(eos.last_frame_number(), 69u);
}

// ---------------------------------------------------------------------------
// Recording: limits, stop, gaps.

// A signal while the player binds or the recorder connects (Ctrl-C as they
// start) interrupts libzmq with EINTR; they make the call again rather than
// fail to start ("cannot bind ...: Interrupted system call"). A handler
// without SA_RESTART, sent every 20 us, through 100 starts of each.
TEST(ReplayStart, SignalsWhileStartingDoNotStopThem) {
  const std::string dir = test::temp_dir("signals");
  SynthOptions a;
  a.duration_s = 0.2;
  const std::string clip = write_clip(dir + "/ivy.bvh", a);
  const test::SignalStorm storm;
  ASSERT_TRUE(storm.installed());
  for (int i = 0; i < 100; ++i) {
    try {
      replay::Player player(play_options({clip}));
      replay::Recorder recorder(record_options(player.endpoint(),
                                               dir + "/out-" + std::to_string(i) + ".rsrec", {},
                                               replay::RecordFormat::kNative));
    } catch (const std::exception& e) {
      ADD_FAILURE() << "start " << i << " failed: " << e.what();
      break;
    }
  }
}

// A whole play under the same signals: the wait for a subscriber, the
// reading of subscriptions between frames and the sends see EINTR and go
// on; every frame is sent and the play ends as a play, not an error.
TEST(ReplayStart, APlayUnderSignalsSendsEveryFrame) {
  const std::string dir = test::temp_dir("signals-play");
  SynthOptions a;
  a.duration_s = 1;
  const std::string clip = write_clip(dir + "/jo.bvh", a);
  const Motion m = io::read_bvh(clip);
  const auto frames =  // resampled to the default 20 Hz
      static_cast<std::uint64_t>(resampled_frame_count(m.frame_count(), m.frame_time_s, 0.05));
  for (int i = 0; i < 20; ++i) {
    replay::PlayOptions o = play_options({clip});
    o.wait_subscribers = 1;
    replay::Player player(o);
    std::atomic<bool> done{false};
    std::thread tap_thread([&] {
      Tap tap(player.endpoint());
      while (!done.load()) tap.poll(20ms);
    });
    replay::PlaySummary sum;
    {
      const test::SignalStorm storm;
      ASSERT_TRUE(storm.installed());
      try {
        sum = player.run(kNever);
      } catch (const std::exception& e) {
        ADD_FAILURE() << "play " << i << " failed: " << e.what();
      }
    }
    done = true;
    tap_thread.join();
    EXPECT_FALSE(sum.interrupted) << i;
    EXPECT_EQ(sum.frames_sent, frames) << i;
    if (HasFailure()) break;
  }
}

TEST(ReplayRecord, FrameLimitStopsWithACompleteFile) {
  const std::string dir = test::temp_dir("limit");
  const replay::PlayOptions o = looping_walk(dir + "/gus.bvh");
  replay::Player player(o);
  replay::RecordOptions ro = record_options(player.endpoint(), dir + "/out.bvh", {});
  ro.max_frames = 50;
  ro.duration_s = 20;  // a safety net: the test fails on stopped_by if it is ever needed
  auto recorder = std::make_unique<replay::Recorder>(ro);
  volatile std::sig_atomic_t stop_player = 0;
  std::thread play([&] { (void)player.run(stop_player); });
  const replay::RecordSummary sum = recorder->run(kNever);
  recorder.reset();  // gone, as a process that exits: the player need not wait for it
  stop_player = 1;
  play.join();
  EXPECT_EQ(sum.stopped_by, "--frames");
  const Motion out = io::read_bvh(dir + "/out.bvh");
  EXPECT_EQ(out.frame_count(), 50);
  EXPECT_EQ(out.frame_time_s, 0.05);
  ASSERT_EQ(sum.subjects.size(), 1u);
  EXPECT_EQ(sum.subjects[0].frames, 50u);
  EXPECT_EQ(sum.subjects[0].path, dir + "/out.bvh");
  // The BVH's journal is gone once the BVH is written.
  EXPECT_EQ(names_in(dir), (std::vector<std::string>{"gus.bvh", "out.bvh"}));
}

// A second take recorded under the name of the first does not replace it:
// it takes out-2.bvh, in both formats, and says so; --overwrite replaces.
TEST(ReplayRecord, ATakeNeverReplacesAnotherUnlessAsked) {
  const std::string dir = test::temp_dir("keep");
  const replay::PlayOptions o = looping_walk(dir + "/kim.bvh");
  replay::Player player(o);
  volatile std::sig_atomic_t stop_player = 0;
  std::thread play([&] { (void)player.run(stop_player); });
  // One take of 20 frames into `out`; the path written and what it said.
  const auto take = [&](const std::string& out, replay::RecordFormat format, bool overwrite) {
    replay::RecordOptions ro = record_options(player.endpoint(), out, {}, format);
    ro.max_frames = 20;
    ro.duration_s = 20;
    ro.overwrite = overwrite;
    replay::Recorder recorder(ro);
    std::string said;
    recorder.set_status([&](const std::string& line) { said += line + "\n"; });
    const replay::RecordSummary sum = recorder.run(kNever);
    EXPECT_EQ(sum.stopped_by, "--frames");
    return std::make_pair(sum.subjects.at(0).path, said);
  };
  const std::string out = dir + "/out.bvh";
  EXPECT_EQ(take(out, replay::RecordFormat::kBvh, false).first, out);
  const std::string first = io::read_file(out);
  const auto [second, said] = take(out, replay::RecordFormat::kBvh, false);
  EXPECT_EQ(second, dir + "/out-2.bvh");
  EXPECT_NE(said.find(out + " exists and is kept: kim's take will be written as " + dir +
                      "/out-2.bvh; --overwrite replaces it"),
            std::string::npos)
      << said;
  EXPECT_NE(said.find("-o " + dir + "/out-2.bvh)"), std::string::npos) << said;  // the crash hint
  EXPECT_EQ(io::read_file(out), first);
  EXPECT_EQ(io::read_bvh(second).frame_count(), 20);
  EXPECT_EQ(take(out, replay::RecordFormat::kBvh, true).first, out);
  const std::string native = dir + "/out.rsrec";
  EXPECT_EQ(take(native, replay::RecordFormat::kNative, false).first, native);
  EXPECT_EQ(take(native, replay::RecordFormat::kNative, false).first, dir + "/out-2.rsrec");
  EXPECT_EQ(io::read_recording(dir + "/out-2.rsrec").frame_count(), 20u);
  stop_player = 1;
  play.join();
  EXPECT_EQ(names_in(dir), (std::vector<std::string>{"kim.bvh", "out-2.bvh", "out-2.rsrec",
                                                     "out.bvh", "out.rsrec"}));
}

TEST(ReplayRecord, StopMidStreamWritesWhatArrived) {
  const std::string dir = test::temp_dir("stop");
  const replay::PlayOptions o = looping_walk(dir + "/hal.bvh");
  replay::Player player(o);
  RecorderThread rec(
      record_options(player.endpoint(), dir + "/hal.bvh.out", {}, replay::RecordFormat::kNative));
  volatile std::sig_atomic_t stop_player = 0;
  std::thread play([&] { (void)player.run(stop_player); });
  const bool arrived = wait_until([&] { return rec.recorder.frames_recorded() >= 100; }, 10s);
  // Stopped while the player still floods it: what SIGINT does.
  rec.stop = 1;
  rec.thread.join();
  stop_player = 1;
  play.join();
  ASSERT_TRUE(arrived);
  ASSERT_EQ(rec.error, "");
  EXPECT_EQ(rec.summary.stopped_by, "a signal");
  const io::Recording r = io::read_recording(dir + "/hal.bvh.out");
  EXPECT_EQ(r.frame_count(), rec.summary.subjects.at(0).frames);
  EXPECT_GE(r.frame_count(), 100u);
  // Nothing else is in the folder: no temporary file stayed behind.
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 2u);  // the clip and the recording
}

class RawSource {
 public:
  RawSource() {
    pub_.set(zmq::sockopt::linger, 1000);
    pub_.bind("tcp://127.0.0.1:*");
    endpoint = pub_.get(zmq::sockopt::last_endpoint);
  }
  void send(const std::string& topic, const std::string& payload) {
    ASSERT_TRUE(io::send_envelope(pub_, topic, payload));
  }
  std::string endpoint;

 private:
  zmq::context_t context_{1};
  zmq::socket_t pub_{context_, zmq::socket_type::pub};
};

// Half a second of the synthetic walk at 20 fps.
Motion short_walk() {
  SynthOptions a;
  a.duration_s = 0.5;
  a.fps = 20;
  return synthesize_gait(a);
}

// The SkeletonUpdate of `skeleton` for `subject`, announced at 20 Hz.
std::string skeleton_update(const std::string& subject, const Skeleton& skeleton) {
  v1::SkeletonUpdate u;
  u.set_subject(subject);
  io::skeleton_to_proto(skeleton, u.mutable_skeleton());
  u.set_nominal_frame_rate_hz(20);
  return u.SerializeAsString();
}

// Row `row` of `clip` as frame number `number`, captured 50 ms a number apart.
v1::Frame clip_frame(const Motion& clip, int row, int number) {
  v1::Frame f;
  f.set_frame_number(static_cast<std::uint64_t>(number));
  f.set_capture_time_us(kStartUs + number * 50000);
  for (int c = 0; c < clip.channel_count(); ++c)
    f.add_channels(static_cast<float>(clip.values(row, c)));
  return f;
}

// Sends each subject's skeleton until the recorder has them all.
bool announce(RawSource& source, const RecorderThread& rec,
              const std::vector<std::pair<std::string, const Skeleton*>>& subjects) {
  std::vector<std::pair<std::string, std::string>> updates;
  for (const auto& [name, skeleton] : subjects)
    updates.emplace_back("skeleton/" + name, skeleton_update(name, *skeleton));
  return wait_until(
      [&] { return rec.recorder.subjects_ready() == static_cast<int>(subjects.size()); }, 10s,
      [&] {
        for (const auto& [topic, bytes] : updates) source.send(topic, bytes);
      });
}

std::string end_of_stream(std::uint64_t last_frame_number) {
  v1::EndOfStream e;
  e.set_last_frame_number(last_frame_number);
  return e.SerializeAsString();
}

// A jump in frame numbers: reported, and held in the BVH.
TEST(ReplayRecord, GapsAreReportedAndHeldInTheBvh) {
  const std::string dir = test::temp_dir("gaps");
  const Motion clip = short_walk();
  for (replay::RecordFormat format : {replay::RecordFormat::kBvh, replay::RecordFormat::kNative}) {
    const bool bvh = format == replay::RecordFormat::kBvh;
    RawSource source;
    const std::string out = dir + (bvh ? "/ivy.bvh" : "/ivy.rsrec");
    RecorderThread rec(record_options(source.endpoint, out, {"ivy"}, format));
    ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}}));
    for (int n : {0, 1, 2, 5, 6})
      source.send("frame/ivy", clip_frame(clip, n, n).SerializeAsString());
    source.send("eos/ivy", end_of_stream(6));
    ASSERT_TRUE(rec.finish());
    ASSERT_EQ(rec.error, "");
    const replay::RecordSubjectSummary& s = rec.summary.subjects.at(0);
    EXPECT_EQ(s.frames, 5u);
    EXPECT_EQ(s.gaps, 1u);
    EXPECT_EQ(s.missing, 2u);
    const std::string line = replay::format_summary(rec.summary);
    EXPECT_NE(line.find("1 gap, 2 frame numbers missing"), std::string::npos) << line;
    if (bvh) {
      EXPECT_EQ(s.held, 2u);
      EXPECT_NE(line.find("holding the previous frame"), std::string::npos) << line;
      const Motion m = io::read_bvh(out);
      ASSERT_EQ(m.frame_count(), 7);
      EXPECT_EQ(m.frame_time_s, 0.05);
      for (int c = 0; c < m.channel_count(); ++c) {
        EXPECT_EQ(m.values(3, c), m.values(2, c));
        EXPECT_EQ(m.values(4, c), m.values(2, c));
        EXPECT_NEAR(m.values(5, c), clip.values(5, c), 1e-4 + 1e-6 * std::fabs(clip.values(5, c)));
      }
    } else {
      EXPECT_EQ(io::read_recording(out).frame_count(), 5u);  // a recording keeps the gap
    }
  }
}

// A source that restarts counts its frames from the start again, later in
// time. A BVH holds increasing frames only: the take so far is kept, and the
// frames after the restart are a new take beside it (they were all left out
// until their numbers passed the old ones). A frame number that goes back in
// time too is a stray, left out as before. One file (-o) and a folder alike.
TEST(ReplayRecord, ARestartedSourceBeginsANewTake) {
  const Motion clip = short_walk();
  // One file, a folder, and one file whose name is taken (the takes are named
  // from the name the first one gets: ivy-2.bvh, ivy-2-take2.bvh).
  for (const int mode : {0, 1, 2}) {
    const bool folder = mode == 1;
    const std::string dir = test::temp_dir("restart");
    if (mode == 2) std::ofstream(dir + "/ivy.bvh") << "an older take";
    const std::string first = dir + (mode == 2 ? "/ivy-2.bvh" : "/ivy.bvh");
    const std::string second = dir + (mode == 2 ? "/ivy-2-take2.bvh" : "/ivy-take2.bvh");
    RawSource source;
    std::vector<std::string> said;
    std::mutex said_mutex;
    RecorderThread rec(record_options(source.endpoint, folder ? dir + "/" : dir + "/ivy.bvh",
                                      {"ivy"}, replay::RecordFormat::kBvh),
                       [&](const std::string& line) {
                         std::lock_guard<std::mutex> lock(said_mutex);
                         said.push_back(line);
                       });
    ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}}));
    for (int n = 0; n < 6; ++n)
      source.send("frame/ivy", clip_frame(clip, n, n).SerializeAsString());
    v1::Frame stray = clip_frame(clip, 0, 2);  // number and time both back: a stray
    source.send("frame/ivy", stray.SerializeAsString());
    for (int n = 0; n < 3; ++n) {
      v1::Frame f = clip_frame(clip, n + 6, n);
      f.set_capture_time_us(kStartUs + (20 + n) * 50000);  // the restarted source, later
      source.send("frame/ivy", f.SerializeAsString());
    }
    source.send("eos/ivy", end_of_stream(2));
    ASSERT_TRUE(rec.finish());
    ASSERT_EQ(rec.error, "");
    ASSERT_EQ(rec.summary.subjects.size(), 2u) << replay::format_summary(rec.summary);
    const replay::RecordSubjectSummary& a = rec.summary.subjects[0];
    const replay::RecordSubjectSummary& b = rec.summary.subjects[1];
    EXPECT_EQ(a.path, first);
    EXPECT_EQ(b.path, second);
    EXPECT_EQ(a.frames, 6u);
    EXPECT_EQ(a.ignored, 1u);  // the stray
    EXPECT_EQ(a.left_out[replay::kOutOfOrder], 1u);
    const std::string line = replay::format_summary(rec.summary);
    EXPECT_NE(line.find("1 frame not recorded (1 out of order)"), std::string::npos) << line;
    EXPECT_FALSE(a.eos);
    EXPECT_NE(a.note.find("restarted after frame 5"), std::string::npos) << a.note;
    EXPECT_EQ(b.frames, 3u);
    EXPECT_EQ(b.ignored, 0u);
    EXPECT_TRUE(b.eos);
    const Motion take1 = io::read_bvh(a.path), take2 = io::read_bvh(b.path);
    ASSERT_EQ(take1.frame_count(), 6);
    ASSERT_EQ(take2.frame_count(), 3);
    EXPECT_EQ(take2.frame_time_s, 0.05);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < clip.channel_count(); ++c)
        EXPECT_NEAR(take2.values(r, c), clip.values(r + 6, c),
                    1e-4 + 1e-6 * std::fabs(clip.values(r + 6, c)));
    std::lock_guard<std::mutex> lock(said_mutex);
    EXPECT_TRUE(std::any_of(said.begin(), said.end(), [&](const std::string& l) {
      return l.find("ivy's source restarted") != std::string::npos &&
             l.find(second) != std::string::npos;
    }));
    // No journal is left behind.
    for (const auto& e : std::filesystem::directory_iterator(dir))
      EXPECT_EQ(e.path().string().find("partial"), std::string::npos) << e.path();
  }
}

// A restarted source that announces another skeleton (a new performer's
// offsets) before its first frame: the new skeleton is the new take's, and
// the take before is not said to have changed its skeleton.
TEST(ReplayRecord, ASkeletonThatComesWithARestartIsTheNewTakes) {
  const Motion clip = short_walk();
  Skeleton taller = clip.skeleton;
  taller.joints[1].offset *= 1.1;
  const std::string dir = test::temp_dir("restart-skeleton");
  RawSource source;
  RecorderThread rec(record_options(source.endpoint, dir + "/", {"ivy"}));
  ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}}));
  for (int n = 0; n < 4; ++n) source.send("frame/ivy", clip_frame(clip, n, n).SerializeAsString());
  source.send("skeleton/ivy", skeleton_update("ivy", taller));
  for (int n = 0; n < 3; ++n) {
    v1::Frame f = clip_frame(clip, n, n);
    f.set_capture_time_us(kStartUs + (20 + n) * 50000);
    source.send("frame/ivy", f.SerializeAsString());
  }
  source.send("eos/ivy", end_of_stream(2));
  ASSERT_TRUE(rec.finish());
  ASSERT_EQ(rec.error, "");
  ASSERT_EQ(rec.summary.subjects.size(), 2u);
  const replay::RecordSubjectSummary& a = rec.summary.subjects[0];
  const replay::RecordSubjectSummary& b = rec.summary.subjects[1];
  EXPECT_EQ(a.note.find("skeleton"), std::string::npos) << a.note;
  EXPECT_NE(b.note.find("its skeleton is not the take before's"), std::string::npos) << b.note;
  EXPECT_EQ(io::read_bvh(a.path).skeleton.joints[1].offset, clip.skeleton.joints[1].offset);
  EXPECT_TRUE(
      io::read_bvh(b.path).skeleton.joints[1].offset.isApprox(taller.joints[1].offset, 1e-6));
}

// The take before a restart is written when the next begins (it gets no more
// frames, and keeps no file open); --frames counts the subject's frames over
// its takes; a subject named like another's later take keeps its own file.
TEST(ReplayRecord, ATakeBeforeARestartIsWrittenAtOnceAndTheLimitSpansTakes) {
  const Motion clip = short_walk();
  const std::string dir = test::temp_dir("restart-limit");
  RawSource source;
  std::mutex said_mutex;
  std::vector<std::string> said;
  replay::RecordOptions o =
      record_options(source.endpoint, dir + "/", {"ivy", "ivy-take2"}, replay::RecordFormat::kBvh);
  o.max_frames = 10;
  RecorderThread rec(o, [&](const std::string& line) {
    std::lock_guard<std::mutex> lock(said_mutex);
    said.push_back(line);
  });
  ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}, {"ivy-take2", &clip.skeleton}}));
  for (int n = 0; n < 10; ++n)
    source.send("frame/ivy-take2", clip_frame(clip, n, n).SerializeAsString());
  // ivy: 4 frames, restarted for 3, restarted again for 5 (3 of them under
  // the limit of 10 over its takes).
  int pass = 0;
  for (const int count : {4, 3, 5}) {
    for (int n = 0; n < count; ++n) {
      v1::Frame f = clip_frame(clip, n, n);
      f.set_capture_time_us(kStartUs + (20 * pass + n) * 50000);
      source.send("frame/ivy", f.SerializeAsString());
    }
    // A turn or two of the recorder, and a round of syncs, with the written
    // take's files behind it.
    if (pass++ == 1) std::this_thread::sleep_for(1200ms);
  }
  // The first take is on disk while the recorder still runs.
  EXPECT_TRUE(wait_until([&] { return std::filesystem::exists(dir + "/ivy.bvh"); }, 10s));
  ASSERT_TRUE(rec.finish());  // ends by itself: 10 frames each
  ASSERT_EQ(rec.error, "");
  std::map<std::string, std::uint64_t> frames_at;
  for (const replay::RecordSubjectSummary& s : rec.summary.subjects) frames_at[s.path] = s.frames;
  const std::string line = replay::format_summary(rec.summary);
  EXPECT_EQ(frames_at[dir + "/ivy-take2.bvh"], 10u) << line;
  EXPECT_EQ(frames_at[dir + "/ivy.bvh"], 4u) << line;
  EXPECT_EQ(frames_at[dir + "/ivy-take2-2.bvh"], 3u) << line;  // the other subject's name kept
  EXPECT_EQ(frames_at[dir + "/ivy-take3.bvh"], 3u) << line;    // 10 in all
  // A subject's takes together, subjects as they appeared.
  std::vector<std::string> order;
  for (const replay::RecordSubjectSummary& s : rec.summary.subjects) order.push_back(s.subject);
  EXPECT_EQ(order, (std::vector<std::string>{"ivy", "ivy", "ivy", "ivy-take2"})) << line;
  EXPECT_EQ(io::read_bvh(dir + "/ivy-take3.bvh").frame_count(), 3);
  EXPECT_EQ(io::read_bvh(dir + "/ivy-take2.bvh").frame_count(), 10);
  std::lock_guard<std::mutex> lock(said_mutex);
  EXPECT_TRUE(std::any_of(said.begin(), said.end(), [&](const std::string& l) {
    return l.find("ivy's take so far is written: " + dir + "/ivy.bvh") != std::string::npos;
  }));
  // A written take's journal is gone, and nothing says it could not be
  // written (its closed writer was once flushed again).
  for (const std::string& l : said) EXPECT_EQ(l.find("cannot write"), std::string::npos) << l;
}

// With --through-end a source played again after its end of stream is the
// subject's next take, in either format, and the end of stream stops
// nothing (without it the recording stops there: GapsAreReportedAndHeldInTheBvh
// and the others end by it).
TEST(ReplayRecord, ThroughTheEndASourcePlayedAgainIsTheNextTake) {
  const Motion clip = short_walk();
  for (replay::RecordFormat format : {replay::RecordFormat::kBvh, replay::RecordFormat::kNative}) {
    const bool bvh = format == replay::RecordFormat::kBvh;
    const std::string dir = test::temp_dir("through-end");
    RawSource source;
    replay::RecordOptions o = record_options(source.endpoint, dir + "/", {"ivy"}, format);
    o.through_end = true;
    RecorderThread rec(o);
    ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}}));
    // An end before any frame (a play stopped while it waited) ends no take.
    source.send("eos/ivy", end_of_stream(0));
    for (int n = 0; n < 5; ++n)
      source.send("frame/ivy", clip_frame(clip, n, n).SerializeAsString());
    source.send("eos/ivy", end_of_stream(4));
    for (int n = 0; n < 3; ++n) {
      v1::Frame f = clip_frame(clip, n, n);
      f.set_capture_time_us(kStartUs + (20 + n) * 50000);
      source.send("frame/ivy", f.SerializeAsString());
    }
    const std::string second = dir + (bvh ? "/ivy-take2.bvh" : "/ivy-take2.rsrec");
    EXPECT_TRUE(wait_until(
        [&] {
          return rec.recorder.frames_recorded() == 8 &&
                 std::filesystem::exists(dir + (bvh ? "/ivy.bvh" : "/ivy.rsrec"));
        },
        10s));
    EXPECT_FALSE(rec.finish(500ms));  // the end of stream did not stop it
    ASSERT_EQ(rec.error, "");
    ASSERT_EQ(rec.summary.subjects.size(), 2u) << replay::format_summary(rec.summary);
    EXPECT_EQ(rec.summary.subjects[0].frames, 5u);
    EXPECT_TRUE(rec.summary.subjects[0].eos);
    EXPECT_NE(rec.summary.subjects[0].note.find("ended after frame 4 and began again"),
              std::string::npos)
        << rec.summary.subjects[0].note;
    EXPECT_EQ(rec.summary.subjects[1].path, second);
    EXPECT_EQ(rec.summary.subjects[1].frames, 3u);
    if (bvh)
      EXPECT_EQ(io::read_bvh(second).frame_count(), 3);
    else
      EXPECT_EQ(io::read_recording(second).frame_count(), 3u);
  }
}

// A frame with a NaN (a source's glitch): a BVH cannot hold it, so it is
// left out and its row held over from the frame before, as a lost frame's
// is; the frames after it are the take's, where the whole BVH once failed.
TEST(ReplayRecord, AFrameABvhCannotHoldIsHeldOverNotTheTakesEnd) {
  const std::string dir = test::temp_dir("nan-frame");
  const Motion clip = short_walk();
  RawSource source;
  const std::string out = dir + "/ivy.bvh";
  RecorderThread rec(record_options(source.endpoint, out, {"ivy"}, replay::RecordFormat::kBvh));
  ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}}));
  for (int n = 0; n < 5; ++n) {
    v1::Frame f = clip_frame(clip, n, n);
    if (n == 2) f.set_channels(3, NAN);
    source.send("frame/ivy", f.SerializeAsString());
  }
  source.send("eos/ivy", end_of_stream(4));
  ASSERT_TRUE(rec.finish());
  ASSERT_EQ(rec.error, "");
  const replay::RecordSubjectSummary& s = rec.summary.subjects.at(0);
  EXPECT_EQ(s.frames, 4u);
  EXPECT_EQ(s.ignored, 1u);
  EXPECT_EQ(s.left_out[replay::kNotFinite], 1u);
  EXPECT_EQ(s.gaps, 0u);  // it came: no number is missing
  EXPECT_EQ(s.missing, 0u);
  const std::string line = replay::format_summary(rec.summary);
  EXPECT_NE(line.find("no gaps; 1 frame not recorded (1 with a NaN or infinity); 1 BVH row hold"),
            std::string::npos)
      << line;
  EXPECT_EQ(s.held, 0u);  // no gap to fill
  EXPECT_EQ(s.held_bad, 1u);
  EXPECT_EQ(s.rows, 5u);
  const Motion m = io::read_bvh(out);
  ASSERT_EQ(m.frame_count(), 5);
  for (int c = 0; c < m.channel_count(); ++c) {
    EXPECT_EQ(m.values(2, c), m.values(1, c));
    EXPECT_NEAR(m.values(3, c), clip.values(3, c), 1e-4 + 1e-6 * std::fabs(clip.values(3, c)));
  }
}

// A skeleton the stream carries but a BVH cannot (a joint name with braces):
// said when the first frame comes, that subject stops, the other is
// recorded, and the error is the run's. A native recording takes it.
TEST(ReplayRecord, ASkeletonABvhCannotHoldStopsItsSubjectAtTheFirstFrame) {
  const std::string dir = test::temp_dir("bvh-bad-skeleton");
  const Motion clip = short_walk();
  Skeleton braces = clip.skeleton;
  braces.joints[1].name = "Spine {1}";
  for (replay::RecordFormat format : {replay::RecordFormat::kBvh, replay::RecordFormat::kNative}) {
    const bool bvh = format == replay::RecordFormat::kBvh;
    RawSource source;
    replay::RecordOptions o =
        record_options(source.endpoint, dir + (bvh ? "/b/" : "/n/"), {"ivy", "oak"}, format);
    std::vector<std::string> said;  // read once the recorder's thread is joined
    RecorderThread rec(o, [&](const std::string& l) { said.push_back(l); });
    ASSERT_TRUE(announce(source, rec, {{"ivy", &braces}, {"oak", &clip.skeleton}}));
    for (int n = 0; n < 5; ++n)
      for (const char* name : {"ivy", "oak"})
        source.send(std::string("frame/") + name, clip_frame(clip, n, n).SerializeAsString());
    for (const char* name : {"ivy", "oak"})
      source.send(std::string("eos/") + name, end_of_stream(4));
    ASSERT_TRUE(rec.finish());
    if (!bvh) {
      EXPECT_EQ(rec.error, "");
      EXPECT_EQ(io::read_recording(dir + "/n/ivy.rsrec").frame_count(), 5u);
      continue;
    }
    EXPECT_NE(rec.error.find("ivy.bvh: cannot write BVH: joint 1 has a name that BVH cannot hold"),
              std::string::npos)
        << rec.error;
    EXPECT_TRUE(std::any_of(said.begin(), said.end(), [](const std::string& l) {
      return l.find("BVH cannot hold") != std::string::npos &&
             l.find("recording ivy stops") != std::string::npos;
    }));
    EXPECT_EQ(io::read_bvh(dir + "/b/oak.bvh").frame_count(), 5);
    EXPECT_EQ(names_in(dir + "/b"), std::vector<std::string>{"oak.bvh"});
    // What was written is still told (record prints it before the error).
    const replay::RecordSummary& written = rec.recorder.written_summary();
    ASSERT_EQ(written.subjects.size(), 2u);
    EXPECT_EQ(written.subjects[1].path, dir + "/b/oak.bvh");
    EXPECT_EQ(written.subjects[1].frames, 5u);
    EXPECT_EQ(written.subjects[0].path, "");  // ivy's could not be made
    EXPECT_NE(replay::format_summary(written).find("oak (5 frames"), std::string::npos);
  }
}

// Files are made durable by the recorder's syncer, never on the thread that
// reads the stream: a sync that hangs (a stalled network share) holds up no
// frame and is said after 2 s, and one that fails stops its own subject's file, said with the
// frames its partial file keeps, and no other; it is not tried again.
TEST(ReplayRecord, ASyncThatHangsOrFailsCostsNoOtherSubjectsFrame) {
  const std::string dir = test::temp_dir("record-sync");
  const Motion clip = short_walk();
  RawSource source;
  replay::RecordOptions o =
      record_options(source.endpoint, dir + "/", {"ivy", "oak"}, replay::RecordFormat::kNative);
  std::mutex m;
  std::condition_variable released_cv;
  bool released = false;
  int ivy_syncs = 0, oak_syncs = 0, ivy_waiting = 0;
  std::set<std::thread::id> sync_threads;
  o.sync_file = [&](int fd) -> int {
    std::error_code ec;
    const std::string file = fs::read_symlink("/proc/self/fd/" + std::to_string(fd), ec).string();
    std::unique_lock<std::mutex> lock(m);
    sync_threads.insert(std::this_thread::get_id());
    if (file.find("/oak.rsrec.partial-") != std::string::npos) {
      ++oak_syncs;
      return EIO;
    }
    ++ivy_syncs;
    ++ivy_waiting;
    released_cv.wait(lock, [&] { return released; });
    --ivy_waiting;
    return 0;
  };
  const auto locked = [&](const auto& read) {
    std::lock_guard<std::mutex> lock(m);
    return read();
  };
  std::mutex said_mutex;
  std::vector<std::string> said;
  const auto was_said = [&](const std::string& fragment) {
    std::lock_guard<std::mutex> lock(said_mutex);
    return std::any_of(said.begin(), said.end(),
                       [&](const std::string& l) { return l.find(fragment) != std::string::npos; });
  };
  RecorderThread rec(o, [&](const std::string& l) {
    std::lock_guard<std::mutex> lock(said_mutex);
    said.push_back(l);
  });
  const auto release = [&] {
    {
      std::lock_guard<std::mutex> lock(m);
      released = true;
    }
    released_cv.notify_all();
  };
  // However the test ends, the hung sync is let go before the recorder stops
  // (it waits for the syncer).
  struct OnExit {
    std::function<void()> run;
    ~OnExit() { run(); }
  } release_on_exit{release};
  const std::thread::id reading_thread = rec.thread.get_id();
  ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}, {"oak", &clip.skeleton}}));
  // oak's file opens first, so the syncer's round takes it before ivy's.
  source.send("frame/oak", clip_frame(clip, 0, 0).SerializeAsString());
  ASSERT_TRUE(wait_until([&] { return rec.recorder.frames_recorded() == 1; }, 10s));
  source.send("frame/ivy", clip_frame(clip, 0, 0).SerializeAsString());
  ASSERT_TRUE(wait_until([&] { return locked([&] { return ivy_waiting == 1; }); }, 10s))
      << "no sync of ivy's file began";
  ASSERT_TRUE(wait_until([&] { return was_said("recording oak stops"); }, 10s));
  EXPECT_TRUE(
      was_said("oak.rsrec: cannot write: Input/output error; the 1 frames written before "
               "are in " +
               dir + "/oak.rsrec.partial-"));
  // While ivy's sync hangs, the rest of the take comes in.
  for (int n = 1; n < clip.frame_count(); ++n)
    for (const char* name : {"oak", "ivy"})
      source.send(std::string("frame/") + name, clip_frame(clip, n, n).SerializeAsString());
  EXPECT_TRUE(wait_until(
      [&] {
        return rec.recorder.frames_recorded() == 1 + static_cast<std::uint64_t>(clip.frame_count());
      },
      10s))
      << rec.recorder.frames_recorded() << " frames recorded while a sync hung";
  EXPECT_EQ(locked([&] { return ivy_waiting; }), 1) << "the sync returned by itself";
  // A sync that waits for seconds is said, while it waits.
  EXPECT_TRUE(wait_until([&] { return was_said("so far to make the takes durable"); }, 10s));
  EXPECT_EQ(locked([&] { return ivy_waiting; }), 1);
  release();
  // A round more: ivy's file is synced again, oak's is not.
  EXPECT_TRUE(wait_until([&] { return locked([&] { return ivy_syncs >= 2; }); }, 10s));
  for (const char* name : {"oak", "ivy"})
    source.send(std::string("eos/") + name, end_of_stream(clip.frame_count() - 1));
  ASSERT_TRUE(rec.finish());
  EXPECT_EQ(oak_syncs, 1);
  EXPECT_EQ(sync_threads.count(reading_thread), 0u)
      << "a sync ran on the thread reading the stream";
  EXPECT_EQ(sync_threads.size(), 1u);
  EXPECT_NE(rec.error.find("oak.rsrec: cannot write: Input/output error"), std::string::npos)
      << rec.error;
  EXPECT_EQ(io::read_recording(dir + "/ivy.rsrec").frame_count(),
            static_cast<std::uint64_t>(clip.frame_count()));
  const std::vector<std::string> left = names_in(dir);
  ASSERT_EQ(left.size(), 2u);
  EXPECT_EQ(left[0], "ivy.rsrec");
  ASSERT_EQ(left[1].rfind("oak.rsrec.partial-", 0), 0u) << left[1];
  const std::string partial = dir + "/" + left[1];
  EXPECT_EQ(io::salvage_recording(io::read_file(partial), partial).recording.frame_count(), 1u);
}

// With no descriptor left for the syncer (the process's file limit reached
// as the subject's file opens), that file is synced by the thread that
// reads the stream, through the same sync, and the take is whole.
TEST(ReplayRecord, AFileTheSyncerCannotOpenIsSyncedWhereItIsRead) {
#if defined(__SANITIZE_ADDRESS__)
  // The sanitizers' own checks need a free descriptor (UBSan's vptr check
  // tests memory through a pipe), which this test takes away.
  GTEST_SKIP() << "under the sanitizers, which need descriptors of their own";
#endif
  const std::string dir = test::temp_dir("record-sync-emfile");
  const Motion clip = short_walk();
  RawSource source;
  replay::RecordOptions o =
      record_options(source.endpoint, dir + "/", {"ivy"}, replay::RecordFormat::kNative);
  std::mutex m;
  std::set<std::thread::id> sync_threads;
  o.sync_file = [&](int fd) {
    {
      std::lock_guard<std::mutex> lock(m);
      sync_threads.insert(std::this_thread::get_id());
    }
    return replay::Syncer::fdatasync_file(fd);
  };
  RecorderThread rec(o);
  const std::thread::id reading_thread = rec.thread.get_id();
  ASSERT_TRUE(announce(source, rec, {{"ivy", &clip.skeleton}}));
  // The limit where exactly one descriptor number is free: the partial file
  // takes it, and opening it again for the syncer finds none. Set back
  // however the test ends.
  struct OpenFileLimit {
    rlimit saved{};
    bool set = false;
    ~OpenFileLimit() {
      if (set) ::setrlimit(RLIMIT_NOFILE, &saved);
    }
  } limit_guard;
  ASSERT_EQ(::getrlimit(RLIMIT_NOFILE, &limit_guard.saved), 0);
  std::set<int> open;  // but the listing's own, closed when it is done
  for (const auto& e : fs::directory_iterator("/proc/self/fd")) {
    std::error_code ec;
    const std::string target = fs::read_symlink(e.path(), ec).string();
    if (ec || (target.rfind("/proc/", 0) == 0 && target.size() > 3 &&
               target.compare(target.size() - 3, 3, "/fd") == 0))
      continue;
    open.insert(std::stoi(e.path().filename().string()));
  }
  int limit = 0;
  for (int free = 0; free < 1; ++limit)
    if (!open.count(limit)) ++free;
  rlimit tight = limit_guard.saved;
  tight.rlim_cur = static_cast<rlim_t>(limit);
  ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &tight), 0);
  limit_guard.set = true;
  // Exactly one number free, or the test would not test this.
  const int probe = ::fcntl(0, F_DUPFD_CLOEXEC, 0);
  ASSERT_GE(probe, 0) << "no descriptor number is free under the limit";
  const int second = ::fcntl(0, F_DUPFD_CLOEXEC, 0);
  const int second_errno = errno;
  if (second >= 0) ::close(second);
  ::close(probe);
  ASSERT_LT(second, 0) << "two descriptor numbers are free under the limit";
  ASSERT_EQ(second_errno, EMFILE);
  source.send("frame/ivy", clip_frame(clip, 0, 0).SerializeAsString());
  const bool first = wait_until([&] { return rec.recorder.frames_recorded() == 1; }, 10s);
  ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &limit_guard.saved), 0);
  limit_guard.set = false;
  ASSERT_TRUE(first);
  for (int n = 1; n < clip.frame_count(); ++n)
    source.send("frame/ivy", clip_frame(clip, n, n).SerializeAsString());
  // A second's sync, on the reading thread.
  EXPECT_TRUE(wait_until(
      [&] {
        std::lock_guard<std::mutex> lock(m);
        return sync_threads.count(reading_thread) > 0;
      },
      10s));
  source.send("eos/ivy", end_of_stream(clip.frame_count() - 1));
  ASSERT_TRUE(rec.finish());
  EXPECT_EQ(rec.error, "");
  EXPECT_EQ(sync_threads, std::set<std::thread::id>{reading_thread});
  EXPECT_EQ(io::read_recording(dir + "/ivy.rsrec").frame_count(),
            static_cast<std::uint64_t>(clip.frame_count()));
}

// -o names one file and no subject is named: the subject whose frame comes
// first is recorded; a subject that is only announced (a daemon re-announces
// ended subjects for a while) neither takes the file nor keeps it waiting.
TEST(ReplayRecord, OneFileTakesTheFirstSubjectToSendAFrame) {
  const std::string dir = test::temp_dir("onefile");
  const Motion clip = short_walk();
  RawSource source;
  RecorderThread rec(record_options(source.endpoint, dir + "/one.bvh", {}));
  const auto update = [&](const std::string& subject) {
    v1::SkeletonUpdate u;
    u.set_subject(subject);
    io::skeleton_to_proto(clip.skeleton, u.mutable_skeleton());
    return u.SerializeAsString();
  };
  const std::string stale = update("stale"), fresh = update("fresh"), other = update("other");
  ASSERT_TRUE(wait_until([&] { return rec.recorder.subjects_ready() >= 1; }, 10s,
                         [&] { source.send("skeleton/stale", stale); }));
  source.send("skeleton/fresh", fresh);
  source.send("skeleton/other", other);
  for (int n = 0; n < 4; ++n) {
    for (const char* subject : {"fresh", "other"}) {
      v1::Frame f;
      f.set_frame_number(static_cast<std::uint64_t>(n));
      f.set_capture_time_us(kStartUs + n * 50000);
      for (int c = 0; c < clip.channel_count(); ++c)
        f.add_channels(static_cast<float>(clip.values(n, c)));
      source.send(std::string("frame/") + subject, f.SerializeAsString());
    }
    source.send("skeleton/stale", stale);
  }
  source.send("eos/fresh", v1::EndOfStream().SerializeAsString());
  ASSERT_TRUE(rec.finish());
  ASSERT_EQ(rec.error, "");
  EXPECT_EQ(rec.summary.stopped_by, "end of stream");
  ASSERT_EQ(rec.summary.subjects.size(), 1u);
  EXPECT_EQ(rec.summary.subjects[0].subject, "fresh");
  EXPECT_EQ(rec.summary.not_recorded, (std::vector<std::string>{"other"}));
  EXPECT_EQ(io::read_bvh(dir + "/one.bvh").frame_count(), 4);
}

}  // namespace
}  // namespace restyle
