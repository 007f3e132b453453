// SPDX-License-Identifier: MIT
// The real `restyled` process on loopback TCP (issue 3, acceptance
// "integration test"): the test spawns the executable with a trained style
// library and wildcard ports, reads the bound endpoints from its startup log,
// publishes skeletons and frames on a PUB socket restyled connects to,
// subscribes to its output and talks to its control socket.
//
//  - two subjects at once come out value for value as tools::restyle_live
//    (what `restyle apply --mode live` runs) gives on the same inputs, and as
//    the `restyle` executable itself writes them (to the BVH's 6 decimals);
//  - a style change over the control socket mid-stream ramps: the share of
//    the new style never rises faster than the ramp allows (a stepped change,
//    run in-process through the same filter, is shown to break that bound),
//    and the output is the new style's once the ramp is over;
//  - SIGTERM: restyled exits 0 within a second and the frames it had in hand
//    come out;
//  - it runs itself again with its heap on huge pages, and
//    RESTYLE_HEAP_HUGE_PAGES=0 keeps it from that.
//
// The child is killed (SIGKILL) and reaped by its owner's destructor, so no
// failed assertion leaves a process behind; it also gets PR_SET_PDEATHSIG in
// case the test process itself dies.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "daemon/control_request.hpp"
#include "restyle/core/live_filter.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"
#include "restyle/daemon/heap_pages.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/tools/live_apply.hpp"
#include "support/test_support.hpp"

#ifndef RESTYLED_BIN
#error "RESTYLED_BIN (the path of the restyled executable) must be defined"
#endif
#ifndef RESTYLE_BIN
#error "RESTYLE_BIN (the path of the restyle executable) must be defined"
#endif

namespace restyle {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// ---------------------------------------------------------------------------
// A child process whose stdout and stderr are read into a string.

class Child {
 public:
  // `env`: variables set for the child ("NAME=value"), on top of this
  // process's environment.
  explicit Child(const std::vector<std::string>& argv, const std::vector<std::string>& env = {}) {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe2 failed");
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    std::vector<char*> envp;
    for (char** e = environ; *e; ++e) envp.push_back(*e);
    for (const std::string& e : env) envp.push_back(const_cast<char*>(e.c_str()));
    envp.push_back(nullptr);
    const pid_t parent = getpid();
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      // Only async-signal-safe calls between fork and exec.
      dup2(fds[1], 1);
      dup2(fds[1], 2);
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (getppid() != parent) _exit(127);
      execve(args[0], args.data(), envp.data());
      _exit(127);
    }
    close(fds[1]);
    fd_ = fds[0];
    reader_ = std::thread([this] {
      char buf[4096];
      for (;;) {
        const ssize_t n = read(fd_, buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        std::lock_guard<std::mutex> lock(mutex_);
        if (n <= 0) {
          eof_ = true;
          cv_.notify_all();
          return;
        }
        log_.append(buf, static_cast<size_t>(n));
        cv_.notify_all();
      }
    });
  }
  ~Child() {
    if (!reaped_) {
      kill(pid_, SIGKILL);
      int status = 0;
      waitpid(pid_, &status, 0);
    }
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) close(fd_);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  pid_t pid() const { return pid_; }
  std::string log() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return log_;
  }
  // Waits until the output so far matches `re`; the match and its groups,
  // or nullopt at the deadline or when the child's output ended without it.
  std::optional<std::vector<std::string>> wait_for(const std::regex& re,
                                                   std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      std::smatch m;
      if (std::regex_search(log_, m, re)) return std::vector<std::string>(m.begin(), m.end());
      if (eof_ || cv_.wait_until(lock, deadline) == std::cv_status::timeout) {
        if (std::regex_search(log_, m, re)) return std::vector<std::string>(m.begin(), m.end());
        return std::nullopt;
      }
    }
  }
  // Waits for the exit, up to `timeout`; the wait status, or nullopt. Once
  // it exited, its output is read to the end before this returns (the
  // reader thread may not have taken the last of it yet: a log() that
  // missed restyled's usage line failed a test under load).
  std::optional<int> wait_exit(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      int status = 0;
      const pid_t r = waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        reaped_ = true;
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait_until(lock, std::max(deadline, Clock::now() + 5s), [this] { return eof_; });
        return status;
      }
      if (Clock::now() >= deadline) return std::nullopt;
      std::this_thread::sleep_for(2ms);
    }
  }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int fd_ = -1;
  std::thread reader_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::string log_;
  bool eof_ = false;
};

// ---------------------------------------------------------------------------
// The style library: trained in-process from synthetic takes (walk normal ->
// elderly and active, run normal -> elderly), saved to a file restyled loads.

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
  o.noise_deg = noise_deg;
  o.seed = seed;
  return synthesize_gait(o);
}

StyleLibrary train_synthetic_library() {
  StyleLibrary lib;
  lib.skeleton = bandai_like_skeleton();
  const TrainOptions opts;
  auto train = [&](const std::string& action, double duration_s,
                   const std::vector<std::string>& styles) {
    std::vector<Motion> base_clips = {synth(action, "normal", 0, 0.0, duration_s),
                                      synth(action, "normal", 180, 0.37, duration_s)};
    const std::vector<const Motion*> base = {&base_clips[0], &base_clips[1]};
    ActionModel a = build_action_model(action, "normal", base, opts);
    for (const std::string& style : styles) {
      std::vector<Motion> target_clips = {synth(action, style, 0, 0.11, duration_s),
                                          synth(action, style, 180, 0.48, duration_s)};
      const std::vector<const Motion*> target = {&target_clips[0], &target_clips[1]};
      a.offsets.push_back(train_offset(a, base, target, style, opts));
    }
    lib.actions.push_back(std::move(a));
  };
  train("walk", 8, {"elderly", "active"});
  train("run", 4, {"elderly"});
  return lib;
}

// Bandai takes 1, 3, 5: walk and run, normal -> `style`.
StyleLibrary train_bandai_library(const std::string& dir, const std::string& style) {
  auto path = [&](const std::string& action, const std::string& st, int take) {
    char name[96];
    std::snprintf(name, sizeof name, "/dataset-2_%s_%s_%03d.bvh", action.c_str(), st.c_str(), take);
    return dir + name;
  };
  StyleLibrary lib;
  for (const char* action : {"walk", "run"}) {
    std::vector<Motion> base_clips, target_clips;
    for (int t : {1, 3, 5}) {
      base_clips.push_back(io::read_bvh(path(action, "normal", t)));
      target_clips.push_back(io::read_bvh(path(action, style, t)));
    }
    std::vector<const Motion*> base, target;
    for (const Motion& m : base_clips) base.push_back(&m);
    for (const Motion& m : target_clips) target.push_back(&m);
    if (lib.actions.empty()) lib.skeleton = base_clips.front().skeleton;
    ActionModel a = build_action_model(action, "normal", base, TrainOptions{});
    a.offsets.push_back(train_offset(a, base, target, style, TrainOptions{}));
    lib.actions.push_back(std::move(a));
  }
  return lib;
}

// A library written to a file and read back: the test's references use what
// restyled loads.
struct LibraryFile {
  std::string path;
  StyleLibrary library;
};
LibraryFile save(const StyleLibrary& lib, const std::string& tag) {
  LibraryFile f;
  f.path = test::temp_dir(tag) + "/lib.rslib";
  io::save_library(f.path, lib);
  f.library = io::load_library(f.path);
  return f;
}

// ---------------------------------------------------------------------------
// The test side of one restyled: a source PUB it connects to, a SUB on its
// output and a REQ on its control socket.

struct Message {
  std::string topic;
  std::string payload;
};

std::optional<Message> receive(zmq::socket_t& s, std::chrono::milliseconds timeout) {
  zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
  if (zmq::poll(&item, 1, timeout) <= 0) return std::nullopt;
  zmq::message_t t, p;
  if (io::recv_envelope(s, t, p) < 1) return std::nullopt;
  return Message{t.to_string(), p.to_string()};
}

// A subject's frames as floats (what goes on the wire), capture times as
// restyle_live stamps them (frame index x frame time, rounded to us).
struct Take {
  std::string subject;
  Motion clip;
  std::vector<std::vector<float>> frames;
  std::vector<std::int64_t> time_us;
};
Take take_of(const std::string& subject, const Motion& clip) {
  Take t;
  t.subject = subject;
  t.clip = clip;
  for (int i = 0; i < clip.frame_count(); ++i) {
    std::vector<float> f(static_cast<size_t>(clip.channel_count()));
    for (int c = 0; c < clip.channel_count(); ++c)
      f[static_cast<size_t>(c)] = static_cast<float>(clip.values(i, c));
    t.frames.push_back(std::move(f));
    t.time_us.push_back(static_cast<std::int64_t>(std::llround(i * clip.frame_time_s * 1e6)));
  }
  return t;
}

class RestyledProcess : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    synthetic_ = new LibraryFile(save(train_synthetic_library(), "integration"));
  }
  static void TearDownTestSuite() {
    delete synthetic_;
    synthetic_ = nullptr;
  }

  // Starts restyled on `model` with wildcard loopback ports; HWMs far above
  // anything a test sends, so that no frame is lost to them.
  void start(const std::string& model, const std::vector<std::string>& extra = {},
             const std::vector<std::string>& env = {}) {
    source_.set(zmq::sockopt::linger, 0);
    source_.set(zmq::sockopt::sndhwm, 0);  // unlimited: PUB drops past its HWM
    source_.bind("tcp://127.0.0.1:*");
    std::vector<std::string> argv = {program_,
                                     "--model",
                                     model,
                                     "--sub",
                                     source_.get(zmq::sockopt::last_endpoint),
                                     "--pub",
                                     "tcp://127.0.0.1:*",
                                     "--control",
                                     "tcp://127.0.0.1:*",
                                     "--sub-hwm",
                                     "100000",
                                     "--pub-hwm",
                                     "100000"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    daemon_ = std::make_unique<Child>(argv, env);
    // The startup line: "restyled: model LIB (...), output EP, control EP".
    const auto m = daemon_->wait_for(
        std::regex(R"(output (tcp://127\.0\.0\.1:[0-9]+), control (tcp://127\.0\.0\.1:[0-9]+))"),
        10s);
    ASSERT_TRUE(m) << "restyled did not log its endpoints; its output:\n" << daemon_->log();
    pub_endpoint_ = (*m)[1];
    control_endpoint_ = (*m)[2];
    sink_.set(zmq::sockopt::linger, 0);
    sink_.set(zmq::sockopt::rcvhwm, 0);
    sink_.set(zmq::sockopt::subscribe, "");
    sink_.connect(pub_endpoint_);
    control_.set(zmq::sockopt::linger, 0);
    control_.connect(control_endpoint_);
  }

  void TearDown() override {
    if (HasFailure() && daemon_) std::printf("restyled's output:\n%s\n", daemon_->log().c_str());
    daemon_.reset();  // SIGKILL and reap if still running
  }

  void send(const std::string& topic, const std::string& payload) {
    ASSERT_TRUE(io::send_envelope(source_, topic, payload));
  }

  // Announces `subject` until its skeleton comes back out of restyled: both
  // connections are then up (the slow-joiner handshake).
  void announce(const std::string& subject, const Skeleton& s) {
    v1::SkeletonUpdate u;
    u.set_version(io::kStreamProtocolVersion);
    u.set_subject(subject);
    io::skeleton_to_proto(s, u.mutable_skeleton());
    u.set_nominal_frame_rate_hz(30);
    const std::string payload = u.SerializeAsString();
    const auto deadline = Clock::now() + 10s;
    while (Clock::now() < deadline) {
      send(io::skeleton_topic(subject), payload);
      const auto until = Clock::now() + 100ms;
      while (Clock::now() < until) {
        auto m = receive(sink_, 20ms);
        if (m && m->topic == io::skeleton_topic(subject)) return;
      }
    }
    FAIL() << "the skeleton of " << subject << " never came back";
  }

  void send_frame(const Take& t, int i) {
    v1::Frame f;
    f.set_version(io::kStreamProtocolVersion);
    f.set_subject(t.subject);
    f.set_skeleton_id(t.clip.skeleton.layout_id());
    f.set_frame_number(static_cast<std::uint64_t>(i));
    f.set_capture_time_us(t.time_us[static_cast<size_t>(i)]);
    for (float v : t.frames[static_cast<size_t>(i)]) f.add_channels(v);
    send(io::frame_topic(t.subject), f.SerializeAsString());
  }

  // Takes every frame message waiting (up to `timeout` for the first) into
  // `out` by subject; returns how many.
  int collect(std::map<std::string, std::vector<v1::Frame>>& out,
              std::chrono::milliseconds timeout) {
    int n = 0;
    for (auto m = receive(sink_, timeout); m; m = receive(sink_, 0ms)) {
      const io::Topic topic = io::parse_topic(m->topic);
      if (topic.kind != io::TopicKind::kFrame) continue;
      v1::Frame f;
      EXPECT_TRUE(f.ParseFromString(m->payload));
      out[std::string(topic.subject)].push_back(std::move(f));
      ++n;
    }
    return n;
  }
  // Collects until `expected` frames are in `out` or nothing came for 3 s.
  void collect_all(std::map<std::string, std::vector<v1::Frame>>& out, std::size_t expected) {
    auto total = [&] {
      std::size_t n = 0;
      for (auto& [s, v] : out) n += v.size();
      return n;
    };
    while (total() < expected && collect(out, 3000ms) > 0) {
    }
  }

  v1::ControlReply request(const v1::ControlRequest& req) {
    return test::control_request(control_, req, 5s);
  }
  void set_style(const std::string& subject, const std::string& style, float ramp_s) {
    v1::ControlRequest req;
    req.set_version(io::kStreamProtocolVersion);
    v1::SetStyle* s = req.mutable_set_style();
    s->set_subject(subject);
    s->set_style(style);
    s->set_weight(1.0f);
    s->set_ramp_s(ramp_s);
    const v1::ControlReply reply = request(req);
    EXPECT_TRUE(reply.ok()) << reply.error();
  }
  v1::Stats stats() {
    v1::ControlRequest req;
    req.set_version(io::kStreamProtocolVersion);
    req.mutable_stats();
    return request(req).stats();
  }

  void two_subjects_match_restyle_live(const LibraryFile& lib, const Take& a,
                                       const std::string& style_a, const Take& b,
                                       const std::string& style_b);

  static LibraryFile* synthetic_;
  zmq::context_t context_{1};
  zmq::socket_t source_{context_, zmq::socket_type::pub};
  zmq::socket_t sink_{context_, zmq::socket_type::sub};
  zmq::socket_t control_{context_, zmq::socket_type::req};
  std::string pub_endpoint_, control_endpoint_;
  std::unique_ptr<Child> daemon_;
  std::string program_ = RESTYLED_BIN;  // what start() runs
};
LibraryFile* RestyledProcess::synthetic_ = nullptr;

// The frames of one subject out of restyled must be its input frames in
// order, one out for each in.
void expect_one_out_per_in(const Take& t, const std::vector<v1::Frame>& out) {
  ASSERT_EQ(out.size(), t.frames.size()) << t.subject << ": frames in != frames out";
  for (size_t i = 0; i < out.size(); ++i) {
    ASSERT_EQ(out[i].frame_number(), i) << t.subject;
    ASSERT_EQ(out[i].capture_time_us(), t.time_us[i]) << t.subject;
    ASSERT_EQ(static_cast<size_t>(out[i].channels_size()), t.frames[i].size()) << t.subject;
  }
}

// Both subjects stream at once (frames interleaved), each with its own
// style; every output value must be what tools::restyle_live gives.
//
// restyle_live runs the same float filter and then writes, for each channel
// the filter changed, clip + (out_f - in_f) in double (so untouched channels
// keep their double precision). From restyled's float out_f the test forms
// exactly that double and requires it to equal restyle_live's value bit for
// bit, and requires unchanged channels to be unchanged in both: no tolerance.
void RestyledProcess::two_subjects_match_restyle_live(const LibraryFile& lib, const Take& a,
                                                      const std::string& style_a, const Take& b,
                                                      const std::string& style_b) {
  announce(a.subject, a.clip.skeleton);
  announce(b.subject, b.clip.skeleton);
  // Styles chosen before the first frame, ramp 0: the state restyle_live
  // starts from.
  set_style(a.subject, style_a, 0.0f);
  set_style(b.subject, style_b, 0.0f);

  std::map<std::string, std::vector<v1::Frame>> out;
  const int n = static_cast<int>(std::max(a.frames.size(), b.frames.size()));
  const auto sent_from = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i) {
    if (i < static_cast<int>(a.frames.size())) send_frame(a, i);
    if (i < static_cast<int>(b.frames.size())) send_frame(b, i);
    collect(out, 0ms);
  }
  collect_all(out, a.frames.size() + b.frames.size());
  // Each frame's processing time is its own stretch of the daemon's time
  // (daemon.cpp, turn_clock): none is more than this exchange took, nor are
  // all of them together.
  const auto exchange_us = std::chrono::duration_cast<std::chrono::microseconds>(
                               std::chrono::steady_clock::now() - sent_from)
                               .count();
  std::int64_t processing_sum_us = 0;
  for (const auto& [subject, frames] : out)
    for (const v1::Frame& f : frames) {
      EXPECT_LE(f.processing_latency_us(), exchange_us) << subject << " frame " << f.frame_number();
      processing_sum_us += f.processing_latency_us();
    }
  EXPECT_LE(processing_sum_us, exchange_us);

  const Motion ref_a = tools::restyle_live(lib.library, a.clip, {{style_a, 1.0}}, "");
  const Motion ref_b = tools::restyle_live(lib.library, b.clip, {{style_b, 1.0}}, "");
  const auto check = [&](const Take& t, const Motion& ref, const std::string& style) {
    SCOPED_TRACE(t.subject);
    const std::vector<v1::Frame>& frames = out[t.subject];
    expect_one_out_per_in(t, frames);
    if (HasFatalFailure()) return;
    int restyled = 0, changed_values = 0, mismatches = 0;
    float peak = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      restyled += frames[i].status() == v1::FRAME_STATUS_RESTYLED ? 1 : 0;
      EXPECT_EQ(frames[i].style(), style);
      for (int c = 0; c < t.clip.channel_count(); ++c) {
        const float in_f = t.frames[i][static_cast<size_t>(c)];
        const float out_f = frames[i].channels(c);
        const double clip = t.clip.values(static_cast<Eigen::Index>(i), c);
        const double expected = out_f != in_f ? clip + static_cast<double>(out_f - in_f) : clip;
        const double live = ref.values(static_cast<Eigen::Index>(i), c);
        changed_values += out_f != in_f ? 1 : 0;
        peak = std::max(peak, std::fabs(out_f - in_f));
        if (expected != live && ++mismatches <= 5)
          ADD_FAILURE() << "frame " << i << " channel " << c << ": restyled gives " << out_f
                        << " (input " << in_f << "), restyle_live " << live;
      }
    }
    EXPECT_EQ(mismatches, 0) << "values that differ from restyle_live";
    std::printf(
        "[ restyled ] %s (%s): %zu frames in, %zu out, %d restyled, %d values changed (peak %.2f "
        "deg), %d differ from restyle_live\n",
        t.subject.c_str(), style.c_str(), t.frames.size(), frames.size(), restyled, changed_values,
        peak, mismatches);
    // The comparison is about restyled frames, not pass-through.
    EXPECT_GT(restyled, static_cast<int>(frames.size()) / 2);
    EXPECT_GT(peak, 1.0f);
  };
  check(a, ref_a, style_a);
  check(b, ref_b, style_b);
  const v1::Stats st = stats();
  EXPECT_EQ(st.frames_in(), a.frames.size() + b.frames.size());
  EXPECT_EQ(st.frames_out(), st.frames_in());
  EXPECT_EQ(st.frames_dropped(), 0u);
}

// Bad usage exits 2, as for restyle and restyle-replay (CLI11's own codes
// are 104 to 109); --help exits 0 and lists the options; a model that
// cannot be loaded is a failed start, 1.
TEST(RestyledCommandLine, BadUsageExitsTwoAndABadModelOne) {
  const auto run = [](std::vector<std::string> args) {
    args.insert(args.begin(), RESTYLED_BIN);
    Child c(args);
    const auto status = c.wait_exit(10s);
    EXPECT_TRUE(status) << "restyled did not exit: " << c.log();
    const int code = status && WIFEXITED(*status) ? WEXITSTATUS(*status) : -1;
    return std::make_pair(code, c.log());
  };
  auto [code, log] = run({"--no-such-option"});
  EXPECT_EQ(code, 2) << log;  // CLI11 names the missing --model first
  EXPECT_NE(log.find("--model is required"), std::string::npos) << log;
  std::tie(code, log) =
      run({"--model", "m.rslib", "--sub", "tcp://127.0.0.1:1", "--no-such-option"});
  EXPECT_EQ(code, 2) << log;
  EXPECT_NE(log.find("--no-such-option"), std::string::npos) << log;
  std::tie(code, log) = run({"--model", "m.rslib", "--sub-hwm", "many"});
  EXPECT_EQ(code, 2) << log;
  std::tie(code, log) = run({"--help"});
  EXPECT_EQ(code, 0) << log;
  EXPECT_NE(log.find("--match-hz"), std::string::npos) << log;
  const std::string dir = test::temp_dir("cmdline");
  std::ofstream(dir + "/bad.rslib") << "not a library";
  std::tie(code, log) = run({"--model", dir + "/bad.rslib", "--sub", "tcp://127.0.0.1:1", "--pub",
                             "tcp://127.0.0.1:*", "--control", "tcp://127.0.0.1:*"});
  EXPECT_EQ(code, 1) << log;
  // A port libzmq would cut to 16 bits (:99999 bound :34463) is refused.
  for (const char* option : {"--pub", "--control", "--sub"}) {
    std::vector<std::string> args = {"--model", dir + "/bad.rslib",
                                     "--sub",   "tcp://127.0.0.1:1",
                                     option,    "tcp://127.0.0.1:99999"};
    std::tie(code, log) = run(args);
    EXPECT_EQ(code, 1) << option << ": " << log;
    EXPECT_NE(log.find("endpoint tcp://127.0.0.1:99999: port 99999 is out of range"),
              std::string::npos)
        << log;
  }
  // A --config file's misspelt key is bad usage too: ignored, it left the
  // daemon serving the default (no weight, no style) without a word.
  std::ofstream(dir + "/typo.toml") << "weigth = 0.5\n";
  std::tie(code, log) = run({"--model", dir + "/bad.rslib", "--sub", "tcp://127.0.0.1:1",
                             "--config", dir + "/typo.toml"});
  EXPECT_EQ(code, 2) << log;
  EXPECT_NE(log.find("--config: INI was not able to parse weigth"), std::string::npos) << log;
  // Spelt right, it is read (an out-of-range weight is refused) ...
  std::ofstream(dir + "/weight.toml") << "weight = 1.5\n";
  std::tie(code, log) = run({"--model", dir + "/bad.rslib", "--sub", "tcp://127.0.0.1:1",
                             "--config", dir + "/weight.toml"});
  EXPECT_EQ(code, 2) << log;
  EXPECT_NE(log.find("--weight"), std::string::npos) << log;
  // ... and a good one gets as far as the model.
  std::ofstream(dir + "/good.toml") << "weight = 0.5\nstyle = \"elderly\"\n";
  std::tie(code, log) = run({"--model", dir + "/bad.rslib", "--sub", "tcp://127.0.0.1:1",
                             "--config", dir + "/good.toml"});
  EXPECT_EQ(code, 1) << log;
}

TEST_F(RestyledProcess, TwoSubjectsAtOnceEqualRestyleLive) {
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path));
  // alice walks (towards +Z, a little faster than the training takes); bob
  // runs the other way, a little slower. (No capture wobble: the library is
  // trained on noise-free takes, whose never-moving channels have a spread of
  // ~1e-6 degrees, and the filter then finds no noisy pose near its cycles.)
  const Take alice = take_of("alice", synth("walk", "normal", 0, 0.2, 8, 1.1));
  // bob's name is as long as a subject's may be: its topic (70 bytes) is past
  // what libzmq keeps inside a message (33), so the output's copy of it is a
  // message of its own on the heap, where alice's is inline.
  const std::string bob_name = "bob-" + std::string(io::kMaxSubjectBytes - 4, 'b');
  const Take bob = take_of(bob_name, synth("run", "normal", 180, 0.6, 6, 0.95));
  two_subjects_match_restyle_live(*synthetic_, alice, "active", bob, "elderly");
}

// A frame's processing time starts when restyled turns to it, not at the end
// of the last thing it did before: the idle wait between two frames, or after
// a skeleton, is no frame's processing time (daemon.cpp, turn_clock). Two
// frames a quarter of a second apart each take well under that.
TEST_F(RestyledProcess, AFramesProcessingTimeLeavesOutTheWaitBeforeIt) {
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path));
  const Take alice = take_of("alice", synth("walk", "normal", 0, 0.2, 2, 1.0));
  ASSERT_NO_FATAL_FAILURE(announce(alice.subject, alice.clip.skeleton));
  std::map<std::string, std::vector<v1::Frame>> out;
  constexpr auto kWait = 250ms;
  for (int i = 0; i < 2; ++i) {
    std::this_thread::sleep_for(kWait);
    send_frame(alice, i);
    // Until the frame is out: collect() returns after the first message,
    // which may be the skeleton's repeat (once a second) just before it.
    const auto deadline = Clock::now() + 3s;
    while (out[alice.subject].size() < static_cast<std::size_t>(i + 1) && Clock::now() < deadline)
      collect(out, 100ms);
  }
  const std::vector<v1::Frame>& frames = out[alice.subject];
  ASSERT_EQ(frames.size(), 2u);
  for (const v1::Frame& f : frames)
    EXPECT_LT(f.processing_latency_us(),
              std::chrono::duration_cast<std::chrono::microseconds>(kWait).count() / 2)
        << "frame " << f.frame_number();
}

// The same through the `restyle` executable: `restyle apply --mode live`
// writes BVH with 6 decimals, so the value restyle_live would form from
// restyled's output is compared to the file's to half of the 6th decimal.
TEST_F(RestyledProcess, RestyleApplyLiveExecutableAgrees) {
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path));
  const std::string dir = test::temp_dir("integration-cli");
  // The input as a BVH file, read back: both sides see the same values.
  io::write_bvh(dir + "/in.bvh", synth("walk", "normal", 180, 0.4, 6, 0.9));
  const Take carol = take_of("carol", io::read_bvh(dir + "/in.bvh"));
  {
    Child cli({RESTYLE_BIN, "apply", "--model", synthetic_->path, "--style", "elderly", "--mode",
               "live", dir + "/in.bvh", "-o", dir + "/out.bvh"});
    const auto status = cli.wait_exit(30s);
    ASSERT_TRUE(status) << "restyle apply did not finish";
    ASSERT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << cli.log();
  }
  const Motion cli_out = io::read_bvh(dir + "/out.bvh");
  ASSERT_EQ(cli_out.frame_count(), carol.clip.frame_count());

  announce(carol.subject, carol.clip.skeleton);
  set_style(carol.subject, "elderly", 0.0f);
  std::map<std::string, std::vector<v1::Frame>> out;
  for (int i = 0; i < carol.clip.frame_count(); ++i) {
    send_frame(carol, i);
    collect(out, 0ms);
  }
  collect_all(out, carol.frames.size());
  const std::vector<v1::Frame>& frames = out[carol.subject];
  ASSERT_NO_FATAL_FAILURE(expect_one_out_per_in(carol, frames));
  // Half of the 6th decimal, and a little for the double parsing.
  constexpr double kLimit = 0.5e-6 + 1e-12;
  double worst = 0;
  int over = 0;
  for (size_t i = 0; i < frames.size(); ++i)
    for (int c = 0; c < carol.clip.channel_count(); ++c) {
      // What restyle_live makes of restyled's value (see
      // two_subjects_match_restyle_live), then the BVH's rounding.
      const float in_f = carol.frames[i][static_cast<size_t>(c)];
      const float out_f = frames[i].channels(c);
      const double clip = carol.clip.values(static_cast<Eigen::Index>(i), c);
      const double d = out_f != in_f ? clip + static_cast<double>(out_f - in_f) : clip;
      const double e = std::fabs(d - cli_out.values(static_cast<Eigen::Index>(i), c));
      worst = std::max(worst, e);
      over += e > kLimit ? 1 : 0;
    }
  std::printf("[ restyled ] restyle apply --mode live vs restyled: largest difference %.3g deg\n",
              worst);
  EXPECT_EQ(over, 0) << "values beyond the BVH's 6 decimals; largest difference " << worst;
}

TEST_F(RestyledProcess, TwoBandaiSubjectsAtOnceEqualRestyleLive) {
  RESTYLE_REQUIRE_DATA(dir, "bandai-2");
  const LibraryFile lib = save(train_bandai_library(dir, "elderly"), "integration-bandai");
  ASSERT_NO_FATAL_FAILURE(start(lib.path));
  const Take walker = take_of("walker", io::read_bvh(dir + "/dataset-2_walk_normal_002.bvh"));
  const Take runner = take_of("runner", io::read_bvh(dir + "/dataset-2_run_normal_004.bvh"));
  two_subjects_match_restyle_live(lib, walker, "elderly", runner, "elderly");
}

// ---------------------------------------------------------------------------
// A style change over the control socket, mid-stream.

// Offset out - in of frame i, channel c.
float offset(const std::vector<std::vector<float>>& out, const Take& t, size_t i, int c) {
  return out[i][static_cast<size_t>(c)] - t.frames[i][static_cast<size_t>(c)];
}

// The in-process filter over `t`, `change(i, state)` called before frame i.
template <typename F>
std::vector<std::vector<float>> run_filter(const LiveModel& model, const Take& t,
                                           const std::string& style, F change) {
  SubjectState s = make_subject_state(model);
  EXPECT_TRUE(restyle::set_style(model, s, style, 1.0f, 0.0f));
  std::vector<std::vector<float>> out;
  for (size_t i = 0; i < t.frames.size(); ++i) {
    change(i, s);
    std::vector<float> o(t.frames[i].size());
    process(model, s, t.time_us[i], t.frames[i].data(), o.data());
    out.push_back(std::move(o));
  }
  return out;
}

// Share of the new style in the offset of frame i: the projection of
// (out - from) onto (to - from), over every channel.
double share(const std::vector<std::vector<float>>& out,
             const std::vector<std::vector<float>>& from, const std::vector<std::vector<float>>& to,
             size_t i) {
  double num = 0, den = 0;
  for (size_t c = 0; c < out[i].size(); ++c) {
    const double d = static_cast<double>(to[i][c]) - from[i][c];
    num += (static_cast<double>(out[i][c]) - from[i][c]) * d;
    den += d * d;
  }
  return den > 0 ? num / den : 1.0;
}

TEST_F(RestyledProcess, StyleChangeOverControlRampsWithoutAJump) {
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path));
  const Take alice = take_of("alice", synth("walk", "normal", 0, 0.3, 12));
  const size_t change = 150;  // 5 s in, long after the walk is tracked
  const float ramp_s = 1.0f;
  const size_t ramp_frames = static_cast<size_t>(std::lround(ramp_s * 30));
  announce(alice.subject, alice.clip.skeleton);
  set_style(alice.subject, "elderly", 0.0f);

  // Lock step: each frame's output is awaited before the next frame goes
  // out, and the control request is answered before frame `change` is sent,
  // so restyled applies the change exactly at that frame.
  std::vector<std::vector<float>> out;
  std::vector<v1::Frame> frames;
  for (size_t i = 0; i < alice.frames.size(); ++i) {
    if (i == change) set_style(alice.subject, "active", ramp_s);
    send_frame(alice, static_cast<int>(i));
    std::optional<v1::Frame> got;
    const auto deadline = Clock::now() + 3s;
    while (!got && Clock::now() < deadline) {
      auto m = receive(sink_, 50ms);
      if (!m || m->topic != io::frame_topic(alice.subject)) continue;
      got.emplace();
      ASSERT_TRUE(got->ParseFromString(m->payload));
    }
    ASSERT_TRUE(got) << "no output for frame " << i;
    ASSERT_EQ(got->frame_number(), i);
    out.emplace_back(got->channels().begin(), got->channels().end());
    frames.push_back(*got);
  }

  // References through the same filter in-process: elderly throughout,
  // active throughout, and a *stepped* change (the crossfade skipped) at the
  // same frame.
  const LiveModel model = LiveModel::compile(synthetic_->library);
  const auto none = [](size_t, SubjectState&) {};
  const auto elderly = run_filter(model, alice, "elderly", none);
  const auto active = run_filter(model, alice, "active", none);
  const auto stepped = run_filter(model, alice, "elderly", [&](size_t i, SubjectState& s) {
    if (i != change) return;
    restyle::set_style(model, s, "active", 1.0f, 0.0f);
    s.style_blend = 1.0f;  // no crossfade: the new style at once
  });
  // The same ramp in-process: restyled must have done exactly this.
  const auto ramped = run_filter(model, alice, "elderly", [&](size_t i, SubjectState& s) {
    if (i == change) restyle::set_style(model, s, "active", 1.0f, ramp_s);
  });
  size_t differ = 0;
  for (size_t i = 0; i < out.size(); ++i) differ += out[i] == ramped[i] ? 0 : 1;
  EXPECT_EQ(differ, 0u) << "frames where restyled differs from the in-process filter";
  for (size_t i = 0; i < change; ++i) ASSERT_EQ(out[i], elderly[i]) << i;

  // How fast the new style's share rises, per frame. A ramp of R frames
  // moves it by about 1/R per frame; the bound allows twice that.
  const size_t settle = change + ramp_frames + 15;
  auto fastest_rise = [&](const std::vector<std::vector<float>>& o) {
    double worst = 0;
    for (size_t i = change; i < settle; ++i)
      worst = std::max(worst, share(o, elderly, active, i) - share(o, elderly, active, i - 1));
    return worst;
  };
  const double bound = 2.0 / static_cast<double>(ramp_frames);
  const double rise = fastest_rise(out), rise_stepped = fastest_rise(stepped);
  // And the largest per-frame change of the offset during the ramp, against
  // the same over a second of each style's steady state.
  auto max_step = [&](const std::vector<std::vector<float>>& o, size_t from, size_t to) {
    float worst = 0;
    for (size_t i = from; i < to; ++i)
      for (int c = 0; c < alice.clip.channel_count(); ++c)
        worst = std::max(worst, std::fabs(offset(o, alice, i, c) - offset(o, alice, i - 1, c)));
    return worst;
  };
  const float steady =
      std::max(max_step(elderly, change - 30, change), max_step(active, settle, settle + 30));
  const float during = max_step(out, change, settle);
  const float during_stepped = max_step(stepped, change, settle);
  int reached = -1;  // frames after the change until the share passes 0.95
  for (size_t i = change; i < settle + 30 && reached < 0; ++i)
    if (share(out, elderly, active, i) > 0.95) reached = static_cast<int>(i - change);
  const double half = share(out, elderly, active, change + ramp_frames / 2);
  float after = 0;  // largest distance to the active output once settled
  for (size_t i = settle; i < out.size(); ++i)
    for (int c = 0; c < alice.clip.channel_count(); ++c)
      after = std::max(
          after, std::fabs(out[i][static_cast<size_t>(c)] - active[i][static_cast<size_t>(c)]));
  std::printf(
      "[ ramp     ] %.1f s ramp: share of the new style rises at most %.4f per frame (bound %.4f; "
      "stepped change %.4f); share %.2f at half the ramp, > 0.95 after %d frames; largest "
      "per-frame offset change %.2f deg during the ramp (stepped %.2f, steady %.2f); then within "
      "%.2g deg of the new style\n",
      ramp_s, rise, bound, rise_stepped, half, reached, during, during_stepped, steady, after);
  EXPECT_LE(rise, bound);
  EXPECT_GT(rise_stepped, bound) << "the measure must catch a stepped change";
  EXPECT_LE(during, 1.5f * steady);
  EXPECT_GT(during_stepped, 1.5f * steady) << "the measure must catch a stepped change";
  EXPECT_GT(half, 0.25);
  EXPECT_LT(half, 0.75);
  ASSERT_GE(reached, 0) << "the new style never took over";
  EXPECT_GE(reached, static_cast<int>(0.8 * ramp_frames));
  EXPECT_LE(reached, static_cast<int>(ramp_frames) + 6);
  EXPECT_LT(after, 0.01f);
  EXPECT_EQ(frames[change - 1].style(), "elderly");
  EXPECT_EQ(frames.back().style(), "active");
  EXPECT_EQ(frames.back().status(), v1::FRAME_STATUS_RESTYLED);
}

// ---------------------------------------------------------------------------
// SIGTERM.

TEST_F(RestyledProcess, SigtermExitsZeroWithinASecondAndFinishesTheFramesInHand) {
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path, {"--style", "elderly"}));
  const Take alice = take_of("alice", synth("walk", "normal", 0, 0.0, 6));
  const Take bob = take_of("bob", synth("walk", "normal", 180, 0.5, 6, 1.2));
  announce(alice.subject, alice.clip.skeleton);
  announce(bob.subject, bob.clip.skeleton);
  std::map<std::string, std::vector<v1::Frame>> out;
  // The first 30 frames of each, all out: the stream is flowing.
  const int warm = 30;
  ASSERT_GT(alice.clip.frame_count(), 2 * warm);
  for (int i = 0; i < warm; ++i) {
    send_frame(alice, i);
    send_frame(bob, i);
  }
  collect_all(out, 2 * warm);
  ASSERT_EQ(out["alice"].size() + out["bob"].size(), 2u * warm);
  // Then restyled is frozen (SIGSTOP) while the rest goes out in one burst,
  // so the burst sits on restyled's connection, unread: frames in its hands
  // that it has not handled. SIGTERM is sent, then SIGCONT.
  const int n = alice.clip.frame_count();
  ASSERT_EQ(kill(daemon_->pid(), SIGSTOP), 0);
  for (int i = warm; i < n; ++i) {
    send_frame(alice, i);
    send_frame(bob, i);
  }
  std::this_thread::sleep_for(200ms);  // for libzmq's I/O thread to write the burst out
  const std::size_t out_at_signal = out["alice"].size() + out["bob"].size() + collect(out, 0ms);
  const auto t0 = Clock::now();
  ASSERT_EQ(kill(daemon_->pid(), SIGTERM), 0);
  ASSERT_EQ(kill(daemon_->pid(), SIGCONT), 0);
  std::optional<int> status;
  while (!status && Clock::now() - t0 < 1500ms) {
    collect(out, 5ms);
    status = daemon_->wait_exit(0ms);
  }
  const double exit_s = std::chrono::duration<double>(Clock::now() - t0).count();
  collect(out, 200ms);  // whatever is still on its way
  ASSERT_TRUE(status) << "restyled still running 1.5 s after SIGTERM";
  EXPECT_TRUE(WIFEXITED(*status)) << "restyled did not exit normally (signal "
                                  << (WIFSIGNALED(*status) ? WTERMSIG(*status) : 0) << ")";
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  EXPECT_LT(exit_s, 1.0) << "restyled must exit within a second of SIGTERM";

  // Every frame sent before the signal came out, once, in order: the ones
  // still queued at the signal were finished, not dropped.
  const auto stopped =
      daemon_->wait_for(std::regex(R"(stopping after ([0-9]+) frames in, ([0-9]+) out)"), 1000ms);
  std::printf(
      "[ sigterm  ] %d frames sent, %zu out when SIGTERM was sent, %zu out in all; exit status %d "
      "after %.3f s; restyled says: %s\n",
      2 * n, out_at_signal, out["alice"].size() + out["bob"].size(),
      WIFEXITED(*status) ? WEXITSTATUS(*status) : -1, exit_s,
      stopped ? (*stopped)[0].c_str() : "(no stop line)");
  expect_one_out_per_in(alice, out["alice"]);
  expect_one_out_per_in(bob, out["bob"]);
  ASSERT_TRUE(stopped) << "no 'stopping after' line in restyled's log";
  EXPECT_EQ(std::stoul((*stopped)[1]), 2u * static_cast<unsigned>(n));
  EXPECT_EQ(std::stoul((*stopped)[2]), 2u * static_cast<unsigned>(n));
}

// ---------------------------------------------------------------------------
// The heap on huge pages (daemon/include/restyle/daemon/heap_pages.hpp):
// where the kernel's mode is "madvise", restyled runs itself again (same pid)
// with glibc.malloc.hugetlb=1, and glibc then grows the heap in steps of at
// least 2 MB advised MADV_HUGEPAGE ("hg" in the mapping's VmFlags).

std::string read_file_text(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return {};
  std::string text;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) text.append(buf, n);
  std::fclose(f);
  return text;
}

struct HeapMapping {
  unsigned long long start = 0, end = 0;
  bool advised = false;  // VmFlags has "hg"
};

std::vector<HeapMapping> heap_mappings(pid_t pid) {
  std::istringstream smaps(read_file_text("/proc/" + std::to_string(pid) + "/smaps"));
  std::vector<HeapMapping> heap;
  bool in_heap = false;
  for (std::string line; std::getline(smaps, line);) {
    unsigned long long start = 0, end = 0;
    char dash = 0;
    std::istringstream head(line);
    if (line.rfind("VmFlags:", 0) == 0) {
      if (in_heap) heap.back().advised = (line + " ").find(" hg ") != std::string::npos;
    } else if (head >> std::hex >> start >> dash >> end && dash == '-') {
      in_heap = line.size() >= 6 && line.compare(line.size() - 6, 6, "[heap]") == 0;
      if (in_heap) heap.push_back({start, end, false});
    }
  }
  return heap;
}

std::vector<std::string> environ_of(pid_t pid) {
  const std::string env = read_file_text("/proc/" + std::to_string(pid) + "/environ");
  std::vector<std::string> out;
  std::istringstream in(env);
  for (std::string e; std::getline(in, e, '\0');) out.push_back(e);
  return out;
}

bool has(const std::vector<std::string>& env, const std::string& entry) {
  return std::find(env.begin(), env.end(), entry) != env.end();
}

bool test_environment_is_plain() {
  return !std::getenv("GLIBC_TUNABLES") && !std::getenv("RESTYLE_HEAP_HUGE_PAGES") &&
         !std::getenv("LD_PRELOAD") && !std::getenv(restyle::daemon::kHeapPagesMarker);
}

std::string kernel_thp_mode() {
  const std::string modes = read_file_text("/sys/kernel/mm/transparent_hugepage/enabled");
  for (const char* m : {"always", "madvise", "never"})
    if (modes.find(std::string("[") + m + "]") != std::string::npos) return m;
  return "absent";
}

// restyled's heap is tcmalloc's where the build found it (daemon/CMakeLists.txt):
// the library is mapped into the process, the startup log says so, and the
// glibc heap's tunable is left out.
TEST_F(RestyledProcess, RunsOnTcmallocWhereTheBuildFoundIt) {
  if (!RESTYLED_TCMALLOC) GTEST_SKIP() << "built without tcmalloc (libgoogle-perftools-dev)";
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path));
  const std::string maps = read_file_text("/proc/" + std::to_string(daemon_->pid()) + "/maps");
  EXPECT_NE(maps.find("libtcmalloc_minimal"), std::string::npos) << "tcmalloc is not mapped";
  EXPECT_NE(daemon_->log().find("heap is tcmalloc's"), std::string::npos) << daemon_->log();
  for (const std::string& e : environ_of(daemon_->pid()))
    EXPECT_EQ(e.find("glibc.malloc.hugetlb"), std::string::npos) << e;
}

// A library preloaded over it may replace malloc (heaptrack's hooks, another
// allocator): restyled does not then say its heap is tcmalloc's.
TEST_F(RestyledProcess, OnTcmallocWithAPreloadSaysThePreload) {
  if (!RESTYLED_TCMALLOC) GTEST_SKIP() << "built without tcmalloc (libgoogle-perftools-dev)";
  if (!test_environment_is_plain())
    GTEST_SKIP() << "GLIBC_TUNABLES, RESTYLE_HEAP_HUGE_PAGES or LD_PRELOAD is set for the tests";
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path, {}, {"LD_PRELOAD=libm.so.6"}));
  EXPECT_NE(daemon_->log().find("LD_PRELOAD is set"), std::string::npos) << daemon_->log();
  EXPECT_EQ(daemon_->log().find("heap is tcmalloc's"), std::string::npos) << daemon_->log();
}

// The two tests below run restyled on glibc's heap: restyled itself where it
// is built so, else its twin (restyled_glibc_heap, the same main()).
TEST_F(RestyledProcess, RunsItselfAgainWithItsHeapOnHugePages) {
  if (!test_environment_is_plain())
    GTEST_SKIP() << "GLIBC_TUNABLES, RESTYLE_HEAP_HUGE_PAGES or LD_PRELOAD is set for the tests";
  program_ = RESTYLED_GLIBC_HEAP_BIN;
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path));
  const std::vector<std::string> env = environ_of(daemon_->pid());
  ASSERT_FALSE(env.empty()) << "cannot read /proc/PID/environ";
  const std::string mode = kernel_thp_mode();
#if defined(__SANITIZE_ADDRESS__)
  EXPECT_NE(daemon_->log().find("sanitizer's allocator"), std::string::npos) << daemon_->log();
  EXPECT_FALSE(has(env, "GLIBC_TUNABLES=glibc.malloc.hugetlb=1"));
  return;
#endif
  if (mode != "madvise") {
    // Nothing to gain from running again: said, and not done.
    EXPECT_NE(daemon_->log().find(mode == "always" ? "mode is \"always\"" : "off in this kernel"),
              std::string::npos)
        << daemon_->log();
    EXPECT_FALSE(has(env, "GLIBC_TUNABLES=glibc.malloc.hugetlb=1"));
    return;
  }
  EXPECT_NE(daemon_->log().find("heap on transparent huge pages (GLIBC_TUNABLES"),
            std::string::npos)
      << daemon_->log();
  EXPECT_TRUE(has(env, "GLIBC_TUNABLES=glibc.malloc.hugetlb=1"));
  EXPECT_TRUE(has(env, std::string(restyle::daemon::kHeapPagesMarker) + "=1"));
  // Run again by its own path: its name is still its file's for ps, pgrep
  // and killall (the kernel keeps 15 characters of it).
  const std::string bin = RESTYLED_GLIBC_HEAP_BIN;
  const std::string name = bin.substr(bin.rfind('/') + 1);
  EXPECT_EQ(read_file_text("/proc/" + std::to_string(daemon_->pid()) + "/comm"),
            name.substr(0, 15) + "\n");
  // glibc with the tunable grows the heap in steps of at least 2 MB and
  // advises each of them, the first one included.
  const std::vector<HeapMapping> heap = heap_mappings(daemon_->pid());
  ASSERT_FALSE(heap.empty()) << "no [heap] mapping";
  EXPECT_TRUE(std::any_of(heap.begin(), heap.end(), [](const HeapMapping& m) { return m.advised; }))
      << "no [heap] mapping is advised MADV_HUGEPAGE";
}

TEST_F(RestyledProcess, RestyleHeapHugePagesZeroKeepsTheOrdinaryHeap) {
  if (!test_environment_is_plain())
    GTEST_SKIP() << "GLIBC_TUNABLES, RESTYLE_HEAP_HUGE_PAGES or LD_PRELOAD is set for the tests";
  program_ = RESTYLED_GLIBC_HEAP_BIN;
  ASSERT_NO_FATAL_FAILURE(start(synthetic_->path, {}, {"RESTYLE_HEAP_HUGE_PAGES=0"}));
  const std::vector<std::string> env = environ_of(daemon_->pid());
  ASSERT_FALSE(env.empty()) << "cannot read /proc/PID/environ";
  for (const std::string& e : env) EXPECT_NE(e.rfind("GLIBC_TUNABLES=", 0), 0u) << e;
  for (const HeapMapping& m : heap_mappings(daemon_->pid())) EXPECT_FALSE(m.advised);
#if !defined(__SANITIZE_ADDRESS__)
  EXPECT_NE(daemon_->log().find("RESTYLE_HEAP_HUGE_PAGES=0"), std::string::npos) << daemon_->log();
#endif
}

}  // namespace
}  // namespace restyle
