// SPDX-License-Identifier: MIT
// Faults survived (issue 6): the source publisher dies and comes back, a
// consumer reconnects, restyled itself is stopped with SIGTERM and started
// again under a running source, a model reload meets a corrupt or
// incompatible file, the recorder's folder vanishes or its disk fills, and a
// soak (10 subjects at 20 Hz, as fast as the daemon takes them, an hour of
// capture).
#include <fcntl.h>
#include <signal.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <set>
#include <sstream>

#include "live_fixture.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/replay/recorder.hpp"
#include "restyle/replay/repair.hpp"
#include "support/loopback_port.hpp"

#ifndef RESTYLED_BIN
#error "RESTYLED_BIN (the path of the restyled executable) must be defined"
#endif

namespace restyle {
namespace {

using namespace live_test;
namespace fs = std::filesystem;

std::string tcp(int port) { return "tcp://127.0.0.1:" + std::to_string(port); }

// Binds, retrying while the port is still held by the socket before it.
void bind_retrying(zmq::socket_t& s, const std::string& ep) {
  const auto deadline = Clock::now() + 3s;
  for (;;) {
    try {
      s.bind(ep);
      return;
    } catch (const zmq::error_t&) {
      if (Clock::now() > deadline) throw;
      std::this_thread::sleep_for(20ms);
    }
  }
}

struct FrameOut {
  v1::Frame frame;
  bool ok = false;
};

// The output of one frame sent, or nothing within `timeout`.
FrameOut next_frame(zmq::socket_t& sink, const std::string& subject,
                    std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  FrameOut out;
  while (Clock::now() < deadline) {
    auto m = receive(sink, 5ms);
    if (!m || m->topic != io::frame_topic(subject)) continue;
    out.ok = out.frame.ParseFromString(m->payload);
    return out;
  }
  return out;
}

// Alice's frames of one walk sent to a running daemon in lockstep, each
// waited for at its output (her skeleton every 30 frames). The first
// `lenient_rows` frames may go unanswered while the connections form;
// after them a frame that does not come out within 2 s is counted lost.
struct Lockstep {
  zmq::socket_t& pub;
  zmq::socket_t& sink;
  const Motion& m;
  int row = 0, lost = 0, lenient_rows = 30;

  void send_row() {
    if (row % 30 == 0)
      (void)io::send_envelope(pub, "skeleton/alice", skeleton_payload("alice", m.skeleton));
    const v1::Frame f = frame_of(m, row % m.frame_count(), static_cast<std::uint64_t>(row) + 1,
                                 kEpochUs + row * 33333);
    (void)io::send_envelope(pub, "frame/alice", f.SerializeAsString());
  }
  // `n` frames; how many came out restyled.
  int pump(int n) {
    int restyled = 0;
    for (int k = 0; k < n; ++k, ++row) {
      send_row();
      const FrameOut o = next_frame(sink, "alice", row < lenient_rows ? 100ms : 2000ms);
      if (!o.ok && row >= lenient_rows) ++lost;
      restyled += o.ok && o.frame.status() == v1::FRAME_STATUS_RESTYLED;
    }
    return restyled;
  }
  // For a daemon in another process, which may take seconds to start (under
  // the sanitizers): frames until one comes out, at most `timeout`; every
  // frame after it counts.
  bool connect(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      (void)io::send_envelope(pub, "skeleton/alice", skeleton_payload("alice", m.skeleton));
      send_row();
      ++row;
      if (next_frame(sink, "alice", 100ms).ok) {
        lenient_rows = 0;
        return true;
      }
    }
    return false;
  }
};

// ---------------------------------------------------------------------------
// The source publisher dies mid-stream and a new one binds the same address:
// once with the frame counter carrying on, once (a new process) from 0.

class SourceRestart : public ::testing::TestWithParam<bool> {};

TEST_P(SourceRestart, ResumesWithinACycleAndFadesTheOffsetIn) {
  const bool numbers_restart = GetParam();
  const std::string ep = tcp(test::free_loopback_port());
  const Motion m = walk(20, 30, 1.0, 5);
  const int cycle = static_cast<int>(std::lround(kWalkCycleS * 30));
  RunningDaemon d(loopback_config(write_walk_library("fault-source"), {ep}));
  zmq::context_t ctx(1);
  zmq::socket_t sink(ctx, zmq::socket_type::sub);
  sink.set(zmq::sockopt::linger, 0);
  sink.set(zmq::sockopt::subscribe, "");
  sink.connect(d->pub_endpoint());

  std::vector<v1::Frame> outs;  // by input row; empty frames for rows not sent
  const auto stream = [&](zmq::socket_t& pub, int from, int to, std::uint64_t number_base) {
    // Announce (the protocol: before the first frame), then frames in
    // lockstep; frames sent before the daemon has connected are lost at the
    // source, as PUB does, and do not come out.
    const std::string sk = skeleton_payload("alice", m.skeleton);
    for (int i = from; i < to; ++i) {
      if (i == from || i % 30 == 0) {
        ASSERT_TRUE(io::send_envelope(pub, "skeleton/alice", sk));
      }
      const v1::Frame f =
          frame_of(m, i, number_base + static_cast<std::uint64_t>(i - from), kEpochUs + i * 33333);
      ASSERT_TRUE(io::send_envelope(pub, "frame/alice", f.SerializeAsString()));
      const FrameOut o = next_frame(sink, "alice", 100ms);
      if (o.ok) outs[static_cast<std::size_t>(i)] = o.frame;
    }
  };
  outs.resize(static_cast<std::size_t>(m.frame_count()));
  const int die = 300, back = 330;  // 10 s of walk, then 1 s without a source
  {
    zmq::socket_t pub(ctx, zmq::socket_type::pub);
    pub.set(zmq::sockopt::linger, 0);
    bind_retrying(pub, ep);
    stream(pub, 0, die, 1000);
  }  // the source dies
  ASSERT_EQ(outs[die - 1].status(), v1::FRAME_STATUS_RESTYLED) << "not restyling before the fault";
  const float steady = outs[die - 1].weight();  // the weight applied once settled
  ASSERT_GT(steady, 0.5f);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  bind_retrying(pub, ep);
  stream(pub, back, m.frame_count(), numbers_restart ? 0 : 1000 + back);

  int first_out = -1, first_restyled = -1;
  for (int i = back; i < m.frame_count(); ++i) {
    const v1::Frame& f = outs[static_cast<std::size_t>(i)];
    if (f.frame_number() == 0 && f.capture_time_us() == 0) continue;  // lost at the source
    if (first_out < 0) first_out = i;
    if (f.status() == v1::FRAME_STATUS_RESTYLED) {
      first_restyled = i;
      break;
    }
  }
  ASSERT_GE(first_out, back) << "nothing came out after the source came back";
  EXPECT_LT(first_out - back, 15) << "the daemon took long to reconnect";
  ASSERT_GE(first_restyled, 0) << "never restyled again";
  std::printf(
      "source restart (%s numbers): first frame out %d frames after the restart, "
      "restyled again %d frames (%.2f cycles) later\n",
      numbers_restart ? "restarted" : "continued", first_out - back, first_restyled - first_out,
      (first_restyled - first_out) / double(cycle));
  EXPECT_LE(first_restyled - first_out, cycle) << "not resumed within one cycle";
  // Faded in: the weight climbs from near 0, no frame-to-frame step near a
  // full offset, and no pass-through once it is back.
  float prev = 0;
  EXPECT_LT(outs[static_cast<std::size_t>(first_restyled)].weight(), 0.5f * steady);
  for (int i = first_restyled; i < first_restyled + 30; ++i) {
    const v1::Frame& f = outs[static_cast<std::size_t>(i)];
    EXPECT_EQ(f.status(), v1::FRAME_STATUS_RESTYLED) << "frame " << i;
    EXPECT_LE(f.weight() - prev, 0.35f * steady) << "the offset stepped in at frame " << i;
    prev = f.weight();
  }
  EXPECT_GT(prev, 0.9f * steady) << "the offset did not fade fully back in";
}

INSTANTIATE_TEST_SUITE_P(Numbers, SourceRestart, ::testing::Values(false, true),
                         [](const auto& p) { return p.param ? "FromZero" : "Continued"; });

// ---------------------------------------------------------------------------
// A consumer that reconnects gets the skeleton again, at once: the daemon
// answers every new subscription with the skeletons it covers, and handles
// subscriptions before input on every turn of its loop, so a subscriber
// whose notice woke the poll gets its skeleton before the next frame. One
// that libzmq takes in during a frame's send can get up to one input batch
// of frames first (256), or a millisecond's (the output's events are asked
// at least that often while frames flow); a renderer ignores those, as
// docs/PROTOCOL.md section 4 says. The bound asserted here is the batch
// (this source sends 16 frames a millisecond), and the count is printed.
// Asserted for every reconnect, with one subscription to everything and
// with skeleton/alice + frame/alice, under bursts of frames (the daemon
// often mid-batch). The rounds start once the daemon holds the skeleton
// (before that its frames pass through with no skeleton to send).

TEST(ConsumerReconnect, GetsTheSkeletonBeforeFrames) {
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.bind("tcp://127.0.0.1:*");
  RunningDaemon d(loopback_config(write_walk_library("fault-consumer"),
                                  {pub.get(zmq::sockopt::last_endpoint)}));
  const Motion m = walk(10, 0, 1.0, 6);
  std::atomic<bool> done{false};
  std::thread source([&] {
    const std::string sk = skeleton_payload("alice", m.skeleton);
    for (int i = 0; !done; ++i) {
      if (i % 100 == 0) (void)io::send_envelope(pub, "skeleton/alice", sk);
      const v1::Frame f =
          frame_of(m, i % m.frame_count(), static_cast<std::uint64_t>(i) + 1, kEpochUs + i * 33333);
      (void)io::send_envelope(pub, "frame/alice", f.SerializeAsString());
      // Bursts of 16 frames a millisecond: the daemon is often in the middle
      // of a batch when a subscriber comes in, which is when libzmq could
      // take the subscriber in during a send.
      if (i % 16 == 15) std::this_thread::sleep_for(1ms);
    }
  });
  bool held = false;
  {
    zmq::socket_t probe(ctx, zmq::socket_type::sub);
    probe.set(zmq::sockopt::linger, 0);
    probe.set(zmq::sockopt::subscribe, "skeleton/alice");
    probe.connect(d->pub_endpoint());
    for (const auto t0 = Clock::now(); !held && Clock::now() < t0 + 5s;)
      if (auto mm = receive(probe, 50ms)) held = mm->topic == "skeleton/alice";
  }
  if (!held) {
    done = true;
    source.join();
    FAIL() << "the daemon never had the skeleton";
  }
  int frames_first = 0, rounds = 0, most_before = 0;
  for (int r = 0; r < 20; ++r) {
    for (const bool together : {false, true}) {
      zmq::socket_t sink(ctx, zmq::socket_type::sub);
      sink.set(zmq::sockopt::linger, 0);
      if (together) {
        sink.set(zmq::sockopt::subscribe, "");
      } else {
        sink.set(zmq::sockopt::subscribe, "skeleton/alice");
        sink.set(zmq::sockopt::subscribe, "frame/alice");
      }
      sink.connect(d->pub_endpoint());
      const auto t0 = Clock::now();
      bool skeleton = false;
      int before = 0;
      while (!skeleton && Clock::now() < t0 + 2s) {
        auto mm = receive(sink, 50ms);
        if (!mm) continue;
        skeleton = mm->topic == "skeleton/alice";
        before += !skeleton;
      }
      ++rounds;
      frames_first += before > 0;
      most_before = std::max(most_before, before);
      EXPECT_TRUE(skeleton) << "no skeleton within 2 s of reconnecting";
      EXPECT_LE(before, 256)
          << "the skeleton came after more than one input batch of frames (round " << r
          << (together ? ", one subscription)" : ", two subscriptions)");
    }
  }
  done = true;
  source.join();
  std::printf(
      "consumer reconnect: %d reconnects, all got the skeleton; %d got frames before it "
      "(at most %d)\n",
      rounds, frames_first, most_before);
}

// ---------------------------------------------------------------------------
// restyled (the process) stopped with SIGTERM and started again.

class Restyled {
 public:
  Restyled(const std::vector<std::string>& args, const std::string& log_path,
           const char* binary = RESTYLED_BIN) {
    std::vector<std::string> argv{binary};
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<char*> cargs;
    for (auto& a : argv) cargs.push_back(const_cast<char*>(a.c_str()));
    cargs.push_back(nullptr);
    const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      execv(cargs[0], cargs.data());
      _exit(127);
    }
    ::close(fd);
  }
  ~Restyled() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      int st = 0;
      waitpid(pid_, &st, 0);
    }
  }
  // SIGTERM; the exit status, or -1 when it did not exit within `timeout`.
  int terminate(std::chrono::milliseconds timeout) {
    kill(pid_, SIGTERM);
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      }
      std::this_thread::sleep_for(5ms);
    }
    return -1;
  }
  pid_t pid() const { return pid_; }
  // Resident set size in KiB (from /proc), 0 when unknown.
  long rss_kib() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    std::string line;
    while (std::getline(in, line))
      if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
    return 0;
  }

 private:
  pid_t pid_ = -1;
};

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(RestyledRestart, SigtermExitsCleanlyAndConsumersRecoverByThemselves) {
  const std::string dir = test::temp_dir("fault-restart");
  const std::string model = dir + "/walk.rslib";
  io::save_library(model, walk_library());
  const int in_port = test::free_loopback_port(), out_port = test::free_loopback_port({in_port});
  const std::string in = tcp(in_port), out = tcp(out_port),
                    ctl = tcp(test::free_loopback_port({in_port, out_port}));
  const std::vector<std::string> args{"--model", model,       "--sub", in,        "--pub",
                                      out,       "--control", ctl,     "--style", "elderly"};
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.bind(in);
  const Motion m = walk(10, 0, 1.0, 7);
  std::atomic<bool> done{false};
  std::atomic<int> sent{0};
  std::thread source([&] {  // a replay at 200 frames a second, skeleton every second
    const std::string sk = skeleton_payload("alice", m.skeleton);
    for (int i = 0; !done; ++i) {
      if (i % 200 == 0) (void)io::send_envelope(pub, "skeleton/alice", sk);
      const v1::Frame f =
          frame_of(m, i % m.frame_count(), static_cast<std::uint64_t>(i) + 1, kEpochUs + i * 33333);
      (void)io::send_envelope(pub, "frame/alice", f.SerializeAsString());
      ++sent;
      std::this_thread::sleep_for(5ms);
    }
  });
  zmq::socket_t sink(ctx, zmq::socket_type::sub);
  sink.set(zmq::sockopt::linger, 0);
  sink.set(zmq::sockopt::subscribe, "");
  sink.connect(out);  // once, before the first daemon: it reconnects by itself

  // Until the consumer holds the skeleton and `n` frames have come after it.
  const auto receive_stream = [&](int n, std::chrono::seconds timeout) {
    bool skeleton = false;
    int frames = 0, restyled = 0;
    const auto deadline = Clock::now() + timeout;
    while (frames < n && Clock::now() < deadline) {
      auto msg = receive(sink, 50ms);
      if (!msg) continue;
      if (msg->topic == "skeleton/alice") skeleton = true;
      if (msg->topic == "frame/alice" && skeleton) {
        ++frames;
        v1::Frame f;
        if (f.ParseFromString(msg->payload) && f.status() == v1::FRAME_STATUS_RESTYLED) ++restyled;
      }
    }
    return std::make_pair(frames, restyled);
  };
  for (int round = 0; round < 2; ++round) {
    Restyled d(args, dir + "/restyled.log");
    const auto [frames, restyled] = receive_stream(400, 10s);
    EXPECT_EQ(frames, 400) << "round " << round << ": the consumer did not recover\n"
                           << read_text(dir + "/restyled.log");
    EXPECT_GT(restyled, 100) << "round " << round << ": not restyling";
    const auto t0 = Clock::now();
    EXPECT_EQ(d.terminate(2s), 0) << "SIGTERM: not a clean exit within 2 s";
    EXPECT_LT(Clock::now() - t0, 1s);
    // Nothing comes while it is down.
    while (receive(sink, 100ms)) {
    }
  }
  done = true;
  source.join();
  const std::string log = read_text(dir + "/restyled.log");
  EXPECT_EQ(log.find("AddressSanitizer"), std::string::npos) << log;
  EXPECT_NE(log.find("stopping after"), std::string::npos) << log;
}

// ---------------------------------------------------------------------------
// SIGHUP, the way a stage operator reloads: the process reads its model file
// again. A damaged file put in its place is refused and the model before
// keeps restyling without a frame lost; the whole file put back is loaded.

TEST(RestyledReload, SighupRefusesADamagedFileAndLoadsAWholeOne) {
  const std::string dir = test::temp_dir("fault-sighup");
  const std::string model = dir + "/walk.rslib";
  io::save_library(model, walk_library());
  const std::string good_bytes = io::encode_library(walk_library(), model);
  // Each version goes in under the model's name as an editor or a copy
  // would put it: written beside it, then renamed over it.
  const auto replace_model = [&](const std::string& bytes) {
    const std::string next = dir + "/next.rslib";
    std::ofstream(next, std::ios::binary) << bytes;
    fs::rename(next, model);
  };
  const int in_port = test::free_loopback_port(), out_port = test::free_loopback_port({in_port});
  const int ctl_port = test::free_loopback_port({in_port, out_port});
  const std::vector<std::string> args{"--model",   model,         "--sub",   tcp(in_port),
                                      "--pub",     tcp(out_port), "--style", "elderly",
                                      "--control", tcp(ctl_port)};
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.bind(tcp(in_port));
  zmq::socket_t sink(ctx, zmq::socket_type::sub);
  sink.set(zmq::sockopt::linger, 0);
  sink.set(zmq::sockopt::subscribe, "frame/");
  sink.connect(tcp(out_port));
  const std::string log_path = dir + "/restyled.log";
  Restyled d(args, log_path);
  const auto control_socket = [&] {
    zmq::socket_t c(ctx, zmq::socket_type::req);
    c.set(zmq::sockopt::linger, 0);
    c.connect(tcp(ctl_port));
    return c;
  };
  zmq::socket_t control = control_socket();

  const Motion m = walk(20, 0, 1.0, 9);
  Lockstep source{pub, sink, m};
  // The daemon's counters once `done` holds for them, or the last ones.
  const auto stats_once = [&](const std::function<bool(const v1::Stats&)>& done) {
    v1::Stats last;
    const auto deadline = Clock::now() + 5s;
    while (Clock::now() < deadline) {
      const auto reply = request(control, stats_request());
      if (!reply) {
        // A REQ without its reply cannot send again: a new one.
        control = control_socket();
        continue;
      }
      last = reply->stats();
      if (done(last)) break;
      std::this_thread::sleep_for(20ms);
    }
    return last;
  };
  ASSERT_TRUE(source.connect(10s)) << "no frame out of restyled\n" << read_text(log_path);
  ASSERT_GT(source.pump(150), 60) << "not restyling\n" << read_text(log_path);

  replace_model(good_bytes.substr(0, good_bytes.size() / 3));
  ASSERT_EQ(kill(d.pid(), SIGHUP), 0);
  const v1::Stats refused =
      stats_once([](const v1::Stats& st) { return st.reload_failures() >= 1; });
  EXPECT_EQ(refused.reload_failures(), 1u) << read_text(log_path);
  EXPECT_EQ(refused.reloads(), 0u);
  EXPECT_EQ(source.pump(60), 60) << "frames stopped being restyled after a refused reload";
  std::string log = read_text(log_path);
  EXPECT_NE(log.find("SIGHUP: reloading " + model), std::string::npos) << log;
  EXPECT_NE(log.find("reload failed, still serving " + model), std::string::npos) << log;
  EXPECT_NE(log.find("truncated"), std::string::npos) << "the log does not say why\n" << log;

  replace_model(good_bytes);
  ASSERT_EQ(kill(d.pid(), SIGHUP), 0);
  const v1::Stats loaded = stats_once([](const v1::Stats& st) { return st.reloads() >= 1; });
  EXPECT_EQ(loaded.reloads(), 1u) << read_text(log_path);
  EXPECT_EQ(loaded.reload_failures(), 1u);
  EXPECT_GT(source.pump(150), 60) << "the reloaded model does not restyle";

  const v1::Stats end = stats_once([](const v1::Stats&) { return true; });
  EXPECT_EQ(source.lost, 0) << "frames lost";
  EXPECT_EQ(end.frames_in(), end.frames_out());
  EXPECT_EQ(d.terminate(2s), 0) << "SIGTERM after the reloads: not a clean exit";
  log = read_text(log_path);
  EXPECT_EQ(log.find("AddressSanitizer"), std::string::npos) << log;
}

// ---------------------------------------------------------------------------
// Reloads of bad files keep the old model serving; the reply and the log say why.

TEST(ReloadFault, CorruptOrIncompatibleFilesKeepTheOldModelServing) {
  auto log = std::make_shared<std::ostringstream>();
  const auto previous = spdlog::default_logger();
  spdlog::set_default_logger(std::make_shared<spdlog::logger>(
      "fault-test", std::make_shared<spdlog::sinks::ostream_sink_mt>(*log)));
  const std::string dir = test::temp_dir("fault-reload");
  const std::string model = dir + "/walk.rslib";
  io::save_library(model, walk_library());
  const std::string good_bytes = io::encode_library(walk_library(), model);
  std::vector<std::pair<std::string, std::string>> bad;  // path, what the error must say
  const auto put = [&](const std::string& name, const std::string& bytes, const std::string& why) {
    std::ofstream(dir + "/" + name, std::ios::binary) << bytes;
    bad.emplace_back(dir + "/" + name, why);
  };
  put("truncated.rslib", good_bytes.substr(0, good_bytes.size() / 3), "truncated");
  std::string flipped = good_bytes;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x55);
  put("flipped.rslib", flipped, "CRC-32");
  std::string newer = good_bytes;
  newer[8] = 7;
  put("newer.rslib", newer, "newer restyle");
  put("not-a-library.rslib", "HIERARCHY\nROOT Hips\n", "not a restyle style library");
  put("empty.rslib", "", "is empty");
  bad.emplace_back(dir + "/missing.rslib", "cannot open");
  bad.emplace_back(dir, "is a directory");
  bad.emplace_back("/dev/zero", "is not a regular file");
  // A whole, valid model for another skeleton: the wrong file, mid-show.
  StyleLibrary other = walk_library();
  other.skeleton.joints[3].name = "Other";
  const std::string other_path = dir + "/other-skeleton.rslib";
  io::save_library(other_path, other);
  bad.emplace_back(other_path, other_path +
                                   " does not fit 1 subject the current model restyles: "
                                   "joint 3 is 'Other' in the model");

  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.bind("tcp://127.0.0.1:*");
  {
    RunningDaemon d(loopback_config(model, {pub.get(zmq::sockopt::last_endpoint)}));
    zmq::socket_t sink(ctx, zmq::socket_type::sub);
    sink.set(zmq::sockopt::linger, 0);
    sink.set(zmq::sockopt::subscribe, "");
    sink.connect(d->pub_endpoint());
    zmq::socket_t control(ctx, zmq::socket_type::req);
    control.set(zmq::sockopt::linger, 0);
    control.connect(d->control_endpoint());
    const Motion m = walk(20, 0, 1.0, 8);
    Lockstep source{pub, sink, m};
    source.pump(150);  // connected and restyling
    for (const auto& [path, why] : bad) {
      SCOPED_TRACE(path);
      v1::ControlRequest req;
      req.mutable_reload()->set_path(path);
      const auto reply = request(control, req);
      ASSERT_TRUE(reply.has_value()) << "no reply to the reload of " << path;
      EXPECT_FALSE(reply->ok());
      EXPECT_NE(reply->error().find("reload failed, still serving " + model), std::string::npos)
          << reply->error();
      EXPECT_NE(reply->error().find(why), std::string::npos) << reply->error();
      EXPECT_EQ(reply->model_path(), model);
      EXPECT_NE(log->str().find(why), std::string::npos) << "the log does not say why";
      EXPECT_EQ(source.pump(15), 15) << "frames stopped being restyled after a failed reload";
    }
    // Asked for, the model for another skeleton is loaded: the reply says
    // that alice is passed through, and she is, without a frame lost; the
    // first model back restyles her again.
    v1::ControlRequest force;
    force.mutable_reload()->set_path(other_path);
    force.mutable_reload()->set_force(true);
    const auto forced = request(control, force);
    ASSERT_TRUE(forced.has_value());
    EXPECT_TRUE(forced->ok()) << forced->error();
    EXPECT_EQ(forced->model_path(), other_path);
    ASSERT_EQ(forced->notes_size(), 1);
    EXPECT_NE(forced->notes(0).find("subject 'alice' is passed through"), std::string::npos)
        << forced->notes(0);
    EXPECT_EQ(source.pump(60), 0) << "frames restyled by a model that does not fit them";
    v1::ControlRequest back;
    back.mutable_reload()->set_path(model);
    const auto again = request(control, back);
    ASSERT_TRUE(again.has_value());
    EXPECT_TRUE(again->ok()) << again->error();
    ASSERT_EQ(again->notes_size(), 1);
    EXPECT_NE(again->notes(0).find("subject 'alice' is restyled again"), std::string::npos)
        << again->notes(0);
    const int restyled_back = source.pump(150);
    std::printf("the first model back: %d of 150 frames restyled\n", restyled_back);
    EXPECT_GT(restyled_back, 60) << "the first model back did not restyle alice again";
    const auto st = request(control, stats_request());
    ASSERT_TRUE(st.has_value());
    EXPECT_EQ(st->stats().reload_failures(), bad.size());
    EXPECT_EQ(st->stats().reloads(), 2u);
    EXPECT_EQ(source.lost, 0) << "frames lost";
    EXPECT_EQ(st->stats().frames_in(), st->stats().frames_out());
  }
  spdlog::set_default_logger(previous);
}

// ---------------------------------------------------------------------------
// The recorder: its folder vanishes, or the disk fills while it writes.

struct RecordRun {
  replay::RecordSummary summary;
  std::string error;
  std::vector<std::string> status;  // what the recorder said as it went
};

// Records subjects `a` (`frames_a` frames) and `b` (`frames_b`) into `out`
// (a folder), calling `before_frames` once both skeletons are in and
// `before_stop` once every frame is in (or 5 s have passed) and, when
// `said_first` is given, once the recorder has said it (or 5 s more). When
// `expect_recorded` (at least that many) is fewer than all, it waits instead
// until the count of frames recorded stands still.
RecordRun record_two(
    const std::string& out, int frames_a, int frames_b, const std::function<void()>& before_stop,
    const std::function<void()>& before_frames = [] {}, const std::string& a = "a",
    const std::string& b = "b", int expect_recorded = -1,
    replay::RecordFormat format = replay::RecordFormat::kNative,
    const std::string& said_first = "") {
  if (expect_recorded < 0) expect_recorded = frames_a + frames_b;
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.set(zmq::sockopt::sndhwm, 1000000);
  pub.bind("tcp://127.0.0.1:*");
  replay::RecordOptions o;
  o.sub_endpoint = pub.get(zmq::sockopt::last_endpoint);
  o.output = out + "/";
  o.subjects = {a, b};
  o.format = format;
  auto rec = std::make_unique<replay::Recorder>(o);
  volatile std::sig_atomic_t stop = 0;
  RecordRun result;
  std::mutex status_mutex;  // the recorder's thread says, this one reads
  rec->set_status([&](const std::string& line) {
    const std::lock_guard<std::mutex> lock(status_mutex);
    result.status.push_back(line);
  });
  const auto said = [&](const std::string& fragment) {
    const std::lock_guard<std::mutex> lock(status_mutex);
    return std::any_of(result.status.begin(), result.status.end(),
                       [&](const std::string& l) { return l.find(fragment) != std::string::npos; });
  };
  std::thread t([&] {
    try {
      result.summary = rec->run(stop);
    } catch (const std::exception& e) {  // io::FileError, as recorder.hpp says, is one
      result.error = e.what();
    }
  });
  const Motion m = walk(std::max(frames_a, frames_b) / 30.0 + 0.1, 0, 1.0, 9);
  const auto deadline = Clock::now() + 5s;
  while (rec->subjects_ready() < 2 && Clock::now() < deadline) {
    for (const std::string& s : {a, b})
      (void)io::send_envelope(pub, io::skeleton_topic(s), skeleton_payload(s, m.skeleton));
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(rec->subjects_ready(), 2);
  before_frames();
  for (int i = 0; i < std::max(frames_a, frames_b); ++i)
    for (const auto& [s, n] : {std::pair<std::string, int>{a, frames_a}, {b, frames_b}})
      if (i < n) {
        v1::Frame f = frame_of(m, i, static_cast<std::uint64_t>(i) + 1, kEpochUs + i * 33333);
        f.set_subject(s);
        (void)io::send_envelope(pub, io::frame_topic(s), f.SerializeAsString());
      }
  const auto until = Clock::now() + 5s;
  while (rec->frames_recorded() < static_cast<std::uint64_t>(expect_recorded) &&
         Clock::now() < until)
    std::this_thread::sleep_for(10ms);
  if (expect_recorded == frames_a + frames_b) {
    EXPECT_EQ(rec->frames_recorded(), static_cast<std::uint64_t>(expect_recorded));
  } else {
    // Some are not recorded: until the count has stood still for 300 ms.
    for (std::uint64_t seen = ~0ull; seen != rec->frames_recorded() && Clock::now() < until;) {
      seen = rec->frames_recorded();
      std::this_thread::sleep_for(300ms);
    }
  }
  // What the recorder does at the turn after the last frame (a journal's
  // write, say) comes before the stop changes what it meets.
  for (const auto said_by = Clock::now() + 5s;
       !said_first.empty() && !said(said_first) && Clock::now() < said_by;)
    std::this_thread::sleep_for(10ms);
  before_stop();
  stop = 1;
  t.join();
  return result;
}

TEST(RecorderFault, FolderVanishesGivesAClearError) {
  const std::string dir = test::temp_dir("fault-rec-vanish") + "/takes";
  const RecordRun r = record_two(dir, 40, 40, [&] { fs::remove_all(dir); });
  std::printf("folder vanished: %s\n", r.error.c_str());
  ASSERT_FALSE(r.error.empty()) << "the recorder said nothing when its folder vanished";
  EXPECT_NE(r.error.find(dir), std::string::npos) << r.error;
  EXPECT_FALSE(fs::exists(dir)) << "the recorder silently made the folder again";
}

TEST(RecorderFault, DiskFullGivesAClearErrorAndClosedFilesStayValid) {
  const std::string dir = test::temp_dir("fault-rec-full");
  test::FileSizeLimit limit;  // a full disk
  const RecordRun r = record_two(dir, 20, 400, [&] {
    ASSERT_TRUE(limit.set(64 * 1024));  // "a" fits, "b" (~200 KB) does not
  });
  limit.lift();
  std::printf("disk full: %s\n", r.error.c_str());
  ASSERT_FALSE(r.error.empty()) << "the recorder said nothing when the disk filled";
  EXPECT_NE(r.error.find("b.rsrec"), std::string::npos) << r.error;
  // The file that fitted is whole. What reached the disk of the other is kept
  // in its partial file, named in the error, and salvage reads all of it.
  const io::Recording a = io::read_recording(dir + "/a.rsrec");
  EXPECT_EQ(a.frame_count(), 20u);
  EXPECT_FALSE(fs::exists(dir + "/b.rsrec"));
  std::vector<std::string> partials;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().rfind("b.rsrec.partial-", 0) == 0)
      partials.push_back(e.path().string());
  ASSERT_EQ(partials.size(), 1u) << "the partial file of b is not there";
  const std::string said = "frames written before are in " + partials[0];
  const std::size_t at = r.error.find(said);
  ASSERT_NE(at, std::string::npos) << r.error;
  const auto written = std::stoul(r.error.substr(r.error.rfind("; the ", at) + 6));
  EXPECT_GT(written, 0u) << r.error;
  const io::SalvagedRecording b = io::salvage_recording(io::read_file(partials[0]), partials[0]);
  EXPECT_FALSE(b.ended);
  EXPECT_EQ(b.recording.frame_count(), written);
  std::uint64_t expect = 1;
  for (const io::RecordedMessage& m : b.recording.messages) {
    if (m.kind != io::RecordKind::kFrame) continue;
    v1::Frame f;
    ASSERT_TRUE(f.ParseFromString(m.payload));
    EXPECT_EQ(f.frame_number(), expect++);
  }
}

// A BVH take whose disk fills in the middle (the size limit set after the
// skeletons, lifted before the stop): its journal and its rows' spool fail
// and both are said at once, the rows since are held in memory, and the BVH
// written at the stop holds every frame sent.
TEST(RecorderFault, BvhDiskFullMidTakeCostsMemoryNotFrames) {
  const std::string dir = test::temp_dir("fault-rec-bvh-full");
  test::FileSizeLimit limit;  // a full disk
  const RecordRun r = record_two(
      dir, 20, 400, [&] { ASSERT_TRUE(limit.lift()); },
      [&] { ASSERT_TRUE(limit.set(50 * 1024 + 7)); }, "a", "b", -1, replay::RecordFormat::kBvh,
      "the BVH of b is still written when recording stops");
  limit.lift();
  ASSERT_EQ(r.error, "");
  const auto said = [&](const std::string& fragment) {
    return std::any_of(r.status.begin(), r.status.end(),
                       [&](const std::string& l) { return l.find(fragment) != std::string::npos; });
  };
  EXPECT_TRUE(said("cannot write b's BVH rows into " + dir + " as they come: File too large"));
  EXPECT_TRUE(said("the BVH of b is still written when recording stops"));
  for (const std::string& l : r.status) std::printf("recorder: %s\n", l.c_str());
  const Motion m = walk(400 / 30.0 + 0.1, 0, 1.0, 9);
  for (const auto& [name, frames] : {std::pair<std::string, int>{"a", 20}, {"b", 400}}) {
    const Motion got = io::read_bvh(dir + "/" + name + ".bvh");
    ASSERT_EQ(got.frame_count(), frames) << name;
    for (int i = 0; i < frames; ++i)
      for (int c = 0; c < got.channel_count(); ++c) {
        const double sent = static_cast<float>(m.values(i, c));
        ASSERT_NEAR(got.values(i, c), sent, 1e-6 + 1e-6 * std::fabs(sent))
            << name << " frame " << i << " channel " << c;
      }
  }
  std::set<std::string> left;  // no journal, no spool, no temporary file
  for (const auto& e : fs::directory_iterator(dir)) left.insert(e.path().filename().string());
  EXPECT_EQ(left, (std::set<std::string>{"a.bvh", "b.bvh"}));
}

// The disk fills in the middle of a take: the subject whose file it stops
// keeps, in its partial file, exactly the frames the error counts.
TEST(RecorderFault, DiskFullMidTakeKeepsWhatReachedTheDisk) {
  const std::string dir = test::temp_dir("fault-rec-full-mid");
  test::FileSizeLimit limit;  // a full disk
  // b stops where its file does: how many frames it records depends on when
  // the flush that fails comes, so the count is not waited for.
  const RecordRun r = record_two(
      dir, 20, 400, [] {},
      [&] { ASSERT_TRUE(limit.set(50 * 1024 + 7)); },  // inside a record of "b"
      "a", "b", 20);
  limit.lift();
  std::printf("disk full mid-take: %s\n", r.error.c_str());
  ASSERT_FALSE(r.error.empty());
  EXPECT_EQ(io::read_recording(dir + "/a.rsrec").frame_count(), 20u);
  std::string partial;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().rfind("b.rsrec.partial-", 0) == 0) partial = e.path().string();
  ASSERT_FALSE(partial.empty());
  EXPECT_EQ(fs::file_size(partial), 50u * 1024 + 7);  // written to the limit, a record cut
  const std::size_t at = r.error.find("frames written before are in " + partial);
  ASSERT_NE(at, std::string::npos) << r.error;
  const auto written = std::stoul(r.error.substr(r.error.rfind("; the ", at) + 6));
  const io::SalvagedRecording b = io::salvage_recording(io::read_file(partial), partial);
  EXPECT_GT(written, 50u);
  EXPECT_LT(written, 400u);
  EXPECT_EQ(b.recording.frame_count(), written);
  ASSERT_EQ(b.damage.size(), 1u);
  EXPECT_NE(b.damage[0].why.find("truncated inside frame"), std::string::npos) << b.damage[0].why;
}

// A file that cannot be made at all (its name too long for the system): that
// is the error, and the other subject's file is written.
TEST(RecorderFault, AFileThatCannotBeMadeIsTheError) {
  // A folder whose path leaves room for the probe file, not for a 64-byte
  // subject's partial file (PATH_MAX is 4096).
  std::string dir = test::temp_dir("fault-rec-long");
  while (dir.size() < 4096 - 80)
    dir += "/" + std::string(std::min<std::size_t>(200, 4096 - 80 - dir.size()), 'd');
  fs::create_directories(dir);
  const std::string long_name(64, 'x');
  const RecordRun r = record_two(
      dir, 20, 20, [] {}, [] {}, long_name, "b", 20);
  std::printf("cannot make: %.120s...\n", r.error.c_str());
  EXPECT_NE(r.error.find("File name too long"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find(long_name + ".rsrec"), std::string::npos) << r.error;
  EXPECT_EQ(io::read_recording(dir + "/b.rsrec").frame_count(), 20u);
}

// A recorder killed mid-take (SIGKILL: no handler runs, nothing is closed):
// the frames it had received are in the partial file its stderr named, and
// repair makes of them the file it would have written.
class KilledRecorder : public ::testing::TestWithParam<const char*> {};

TEST_P(KilledRecorder, LeavesWhatItReceivedOnDisk) {
  const std::string format = GetParam();
  const std::string dir = test::temp_dir("fault-rec-kill");
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.bind("tcp://127.0.0.1:*");
  const std::string log = dir + "/record.log";
  Restyled recorder({"record", "--sub", pub.get(zmq::sockopt::last_endpoint), "-o", dir + "/takes/",
                     "--format", format, "--subject", "a"},
                    log, REPLAY_BIN);
  const Motion m = walk(3, 0, 1.0, 9);
  const auto deadline = Clock::now() + 10s;
  while (read_text(log).find("connected to") == std::string::npos && Clock::now() < deadline)
    std::this_thread::sleep_for(20ms);
  // Skeletons until the subscription has surely arrived (repeats are not recorded).
  for (int i = 0; i < 15; ++i) {
    (void)io::send_envelope(pub, io::skeleton_topic("a"), skeleton_payload("a", m.skeleton));
    std::this_thread::sleep_for(20ms);
  }
  const int frames = 60;
  for (int i = 0; i < frames; ++i) {
    v1::Frame f = frame_of(m, i, static_cast<std::uint64_t>(i) + 1, kEpochUs + i * 33333);
    f.set_subject("a");
    (void)io::send_envelope(pub, io::frame_topic("a"), f.SerializeAsString());
  }
  // The partial file, named on the recorder's stderr, until it holds them all.
  std::string partial;
  std::size_t on_disk = 0;
  while (on_disk < frames && Clock::now() < deadline) {
    std::this_thread::sleep_for(20ms);
    std::istringstream words(read_text(log));
    for (std::string w; words >> w;)
      if (w.find(".partial-") != std::string::npos) partial = w;
    if (!partial.empty() && fs::exists(partial))
      on_disk = io::salvage_recording(io::read_file(partial), partial).recording.frame_count();
  }
  ASSERT_EQ(on_disk, static_cast<std::size_t>(frames)) << read_text(log);
  kill(recorder.pid(), SIGKILL);
  EXPECT_EQ(recorder.terminate(5s), 128 + SIGKILL);
  const std::string name = format == "bvh" ? "a.bvh" : "a.rsrec";
  EXPECT_FALSE(fs::exists(dir + "/takes/" + name));
  EXPECT_EQ(
      partial.rfind(dir + "/takes/" + name + (format == "bvh" ? ".rsrec" : "") + ".partial-", 0),
      0u)
      << partial;

  const replay::RepairSummary fixed = replay::repair_recording(partial, dir + "/" + name);
  EXPECT_EQ(fixed.frames, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(fixed.first_frame_number, 1u);
  EXPECT_EQ(fixed.last_frame_number, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(fixed.gaps, 0u);
  EXPECT_FALSE(fixed.ended);
  if (format == "bvh") {
    // The frames as sent, in the skeleton sent, at the capture times' rate.
    const Motion b = io::read_bvh(dir + "/a.bvh");
    ASSERT_EQ(b.frame_count(), frames);
    EXPECT_EQ(b.skeleton.channel_count(), m.skeleton.channel_count());
    EXPECT_NEAR(b.frame_time_s, 0.033333, 1e-6);
    for (int i = 0; i < frames; ++i)
      for (int c = 0; c < m.skeleton.channel_count(); ++c)
        ASSERT_NEAR(b.values(i, c), m.values(i, c), 1e-4) << i << " " << c;
  } else {
    const io::Recording r = io::read_recording(dir + "/a.rsrec");
    EXPECT_EQ(r.frame_count(), static_cast<std::size_t>(frames));
    EXPECT_EQ(r.messages.front().kind, io::RecordKind::kSkeleton);
  }
}

INSTANTIATE_TEST_SUITE_P(Formats, KilledRecorder, ::testing::Values("native", "bvh"),
                         [](const ::testing::TestParamInfo<const char*>& p) {
                           return std::string(p.param);
                         });

// ---------------------------------------------------------------------------
// The soak: 10 subjects at 20 Hz of capture time, as fast as restyled takes
// them (the issue's `--speed max`), through the real process, in windows of
// 10 rounds that must come out whole. The hour of capture by default (a few
// seconds); RESTYLE_SOAK_CAPTURE_S sets another length.

TEST(Soak, TenSubjectsRssFlatAndEveryFrameOut) {
  const char* env = std::getenv("RESTYLE_SOAK_CAPTURE_S");
  const double capture_s = env ? std::atof(env) : 3600.0;
  const int subjects = 10, rate = 20;
  const long frames_each = static_cast<long>(capture_s * rate);
  const std::string dir = test::temp_dir("fault-soak");
  const std::string model = dir + "/walk.rslib";
  io::save_library(model, walk_library());
  const int in_port = test::free_loopback_port(), out_port = test::free_loopback_port({in_port});
  const std::string in = tcp(in_port), out = tcp(out_port),
                    ctl = tcp(test::free_loopback_port({in_port, out_port}));
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.bind(in);
  Restyled d({"--model", model, "--sub", in, "--pub", out, "--control", ctl, "--style", "elderly",
              "--log-level", "warn"},
             dir + "/restyled.log");
  zmq::socket_t sink(ctx, zmq::socket_type::sub);
  sink.set(zmq::sockopt::linger, 0);
  sink.set(zmq::sockopt::subscribe, "");
  sink.connect(out);
  std::vector<Motion> walks;
  for (int s = 0; s < subjects; ++s)
    walks.push_back(walk(12.0, 36.0 * s, 0.8 + 0.04 * s, 100 + static_cast<std::uint64_t>(s)));
  const auto name = [](int s) { return "performer-" + std::to_string(s); };
  // Connected, both ways: every skeleton announced comes back to the sink.
  const auto deadline = Clock::now() + 10s;
  std::set<std::string> seen;
  while (static_cast<int>(seen.size()) < subjects && Clock::now() < deadline) {
    for (int s = 0; s < subjects; ++s)
      (void)io::send_envelope(
          pub, io::skeleton_topic(name(s)),
          skeleton_payload(name(s), walks[static_cast<std::size_t>(s)].skeleton));
    auto mm = receive(sink, 100ms);
    while (mm) {
      seen.insert(mm->topic);
      mm = receive(sink, 1ms);
    }
  }
  ASSERT_EQ(static_cast<int>(seen.size()), subjects);
  // Frames in windows of 10 rounds; each window must come out whole.
  long received = 0, sent = 0, restyled = 0, rss_warm = 0, rss_max = 0;
  std::vector<std::string> topics;
  for (int s = 0; s < subjects; ++s) topics.push_back(io::frame_topic(name(s)));
  const auto t0 = Clock::now();
  for (long i = 0; i < frames_each; ++i) {
    for (int s = 0; s < subjects; ++s) {
      const Motion& w = walks[static_cast<std::size_t>(s)];
      const v1::Frame f = frame_of(w, static_cast<int>(i % w.frame_count()),
                                   static_cast<std::uint64_t>(i) + 1, kEpochUs + i * 50000);
      ASSERT_TRUE(
          io::send_envelope(pub, topics[static_cast<std::size_t>(s)], f.SerializeAsString()));
      ++sent;
    }
    if (i % 10 != 9 && i + 1 != frames_each) continue;
    const auto until = Clock::now() + 5s;
    while (received < sent && Clock::now() < until) {
      auto mm = receive(sink, 20ms);
      if (!mm || mm->topic.rfind("frame/", 0) != 0) continue;  // skeleton repeats
      ++received;
      v1::Frame f;
      if (f.ParseFromString(mm->payload) && f.status() == v1::FRAME_STATUS_RESTYLED) ++restyled;
    }
    if (received != sent) {
      zmq::socket_t c(ctx, zmq::socket_type::req);
      c.set(zmq::sockopt::linger, 0);
      c.connect(ctl);
      const auto st = request(c, stats_request());
      FAIL() << "frames lost at frame " << i << ": " << received << " of " << sent
             << " came out; the daemon says "
             << (st ? st->stats().ShortDebugString() : std::string("nothing"));
    }
    if (rss_warm == 0 && i >= frames_each / 10)
      rss_warm = d.rss_kib();
    else if (rss_warm != 0 && i % 1000 == 999)
      rss_max = std::max(rss_max, d.rss_kib());
  }
  rss_max = std::max(rss_max, d.rss_kib());
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  zmq::socket_t control(ctx, zmq::socket_type::req);
  control.set(zmq::sockopt::linger, 0);
  control.connect(ctl);
  const auto st = request(control, stats_request());
  ASSERT_TRUE(st.has_value());
  std::printf(
      "soak: %d subjects x %ld frames (%.0f s of 20 Hz capture) in %.1f s: %ld in, %llu out "
      "(daemon), %ld received, %ld restyled, %ld lost; RSS %ld KiB after warm-up, %ld KiB "
      "max after\n",
      subjects, frames_each, capture_s, wall, sent,
      static_cast<unsigned long long>(st->stats().frames_out()), received, restyled,
      sent - received, rss_warm, rss_max);
  EXPECT_EQ(st->stats().frames_in(), static_cast<std::uint64_t>(sent));
  EXPECT_EQ(st->stats().frames_out(), static_cast<std::uint64_t>(sent));
  EXPECT_GT(restyled, sent / 2);
#if defined(__SANITIZE_ADDRESS__)
  // ASan keeps freed memory in quarantine (up to 256 MiB), so RSS grows by
  // design there; LeakSanitizer checks leaks in that build instead.
  std::printf("soak: ASan build, RSS not asserted\n");
#else
  EXPECT_LE(rss_max - rss_warm, 1024) << "RSS grew by more than 1 MiB";
#endif
  EXPECT_EQ(d.terminate(2s), 0);
}

}  // namespace
}  // namespace restyle
