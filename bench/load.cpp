// SPDX-License-Identifier: MIT
// The load generator (issue 5). Drives N subjects through a running restyled
// and, in the same run, through the bare forwarder (bench/forwarder.cpp,
// restyled's sockets with nothing in between), and compares the two.
//
// Every phase starts its target (restyled or the forwarder) as a child
// process on fresh loopback ports, publishes skeletons and frames into it
// (PUB, bound here), receives what comes out (SUB on frame/, connected here),
// then stops the child. Two kinds of phase:
//  - flat: N subjects flat out. At most --window frames are in flight (sent
//    and not yet received) so that no high-water mark on the way can be
//    reached (libzmq tells a writer about reads in batches of hwm/2, so the
//    window stays below that) and every loss that shows up is the target's.
//    Gives delivered frames/s.
//  - paced: N subjects at R Hz each, sends spread evenly over the period
//    (or --pacing burst: all subjects at the same instant, as one capture
//    system sending every performer's frame at once). Gives one-way latency
//    from capture_time_us (stamped just before sending) to receipt, on one
//    machine and one clock.
// Each round runs the forwarder and restyled back to back (the order
// alternating between rounds); ratios are taken within a round.
//
// Last line, exactly:
//   ratio_vs_forwarder=<x.xx> frames_per_s=<n> p99_added_us=<n>
// ratio and frames_per_s from the flat phases (restyled's delivered frames/s
// over the forwarder's, medians over rounds of the per-round ratio), p99
// added from the paced phases (restyled's p99 minus the forwarder's, median
// over rounds). Child processes are always stopped (SIGTERM, then SIGKILL;
// they also get SIGTERM if this program dies).
#include <fcntl.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "bench_support.hpp"
#include "restyle/core/angles.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/stream.hpp"
#include "support/loopback_port.hpp"

namespace {

using namespace restyle;
using SteadyClock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) { g_stop = 1; }

std::int64_t wall_us() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

struct Options {
  int subjects = 1000;
  double rate_hz = 20;
  double seconds = 10;
  double flat_seconds = 5;
  int flat_subjects = 0;  // 0 = --subjects
  double warmup_s = 2;
  int rounds = 1;
  int window = 400;
  int hwm = 1000;
  std::string pacing = "spread";
  std::string model;
  std::string restyled = RESTYLE_RESTYLED_PATH;
  std::string forwarder = RESTYLE_FORWARDER_PATH;
  std::string only;  // "", "restyled" or "forwarder"
  std::string work_dir;
  bool keep_logs = false;
  int child_rt_priority = 0;     // SCHED_FIFO priority of both targets, 0 = normal scheduling
  int forwarder_send_batch = 1;  // the forwarder's --send-batch
};

// ---------------------------------------------------------------------------
// Child processes.

std::vector<pid_t> g_children;

int g_child_rt_priority = 0;  // Options::child_rt_priority, for spawn()

pid_t spawn(const std::vector<std::string>& args, const std::string& log_path) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log < 0) throw std::runtime_error("cannot write " + log_path);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);
    if (g_child_rt_priority > 0) {
      // The target and every thread it starts (libzmq's I/O thread inherits
      // the policy) run SCHED_FIFO: a wake-up no longer waits for a core.
      // Before the dup2s, so that a refusal is told on this terminal.
      sched_param sp{};
      sp.sched_priority = g_child_rt_priority;
      if (::sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
        std::perror("load: SCHED_FIFO for the target (needs root or CAP_SYS_NICE)");
        ::_exit(126);
      }
    }
    ::dup2(log, 1);
    ::dup2(log, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(log);
  g_children.push_back(pid);
  return pid;
}

// SIGTERM, up to 3 s for it to exit, then SIGKILL. Returns the exit status.
int stop_child(pid_t pid) {
  int status = 0;
  ::kill(pid, SIGTERM);
  const auto deadline = SteadyClock::now() + std::chrono::seconds(3);
  pid_t r = 0;
  while ((r = ::waitpid(pid, &status, WNOHANG)) == 0 && SteadyClock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (r == 0) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
  }
  g_children.erase(std::remove(g_children.begin(), g_children.end(), pid), g_children.end());
  return status;
}

void stop_all_children() {
  while (!g_children.empty()) stop_child(g_children.back());
}

struct ChildGuard {
  pid_t pid = -1;
  ~ChildGuard() {
    if (pid > 0) stop_child(pid);
  }
};

long rss_kb(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
  return -1;
}

std::string tcp(int port) { return "tcp://127.0.0.1:" + std::to_string(port); }

// ---------------------------------------------------------------------------
// What the sources send.

struct Source {
  std::vector<std::string> names, frame_topics, skeleton_topics, skeleton_payloads;
  std::vector<float> clip, delta;  // frames x channels; delta = step to the next frame
  int channels = 0, frames = 0;
  double frame_us = 0;
  std::uint64_t layout_id = 0;
};

Source make_source(int subjects) {
  Source s;
  const Motion walk = bench::bandai_walk(10, 0.0, 3);
  s.channels = walk.channel_count();
  s.frames = walk.frame_count();
  s.frame_us = walk.frame_time_s * 1e6;
  s.clip = bench::float_frames(walk);
  s.delta.assign(s.clip.size(), 0.0f);
  std::vector<char> angle(static_cast<std::size_t>(s.channels), 0);
  for (int c : rotation_columns(walk.skeleton)) angle[static_cast<std::size_t>(c)] = 1;
  for (int i = 0; i < s.frames; ++i) {
    const int j = (i + 1) % s.frames;
    for (int c = 0; c < s.channels; ++c) {
      const float a = s.clip[static_cast<std::size_t>(i * s.channels + c)];
      const float b = s.clip[static_cast<std::size_t>(j * s.channels + c)];
      s.delta[static_cast<std::size_t>(i * s.channels + c)] =
          angle[static_cast<std::size_t>(c)] ? wrap_deg(b - a) : b - a;
    }
  }
  s.layout_id = walk.skeleton.layout_id();
  v1::SkeletonUpdate u;
  u.set_version(io::kStreamProtocolVersion);
  io::skeleton_to_proto(walk.skeleton, u.mutable_skeleton());
  u.set_nominal_frame_rate_hz(20);
  for (int k = 0; k < subjects; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "performer-%04d", k);
    s.names.emplace_back(name);
    s.frame_topics.push_back(io::frame_topic(name));
    s.skeleton_topics.push_back(io::skeleton_topic(name));
    u.set_subject(name);
    s.skeleton_payloads.push_back(u.SerializeAsString());
  }
  return s;
}

// The pose of a subject at time t: the clip played at its own rate, linear
// between frames (angles on the short arc).
void pose_at(const Source& s, double t_us, float* out) {
  double pos = std::fmod(t_us / s.frame_us, static_cast<double>(s.frames));
  if (pos < 0) pos += s.frames;
  const int i = std::min(static_cast<int>(pos), s.frames - 1);
  const float u = static_cast<float>(pos - i);
  const float* a = s.clip.data() + static_cast<std::size_t>(i) * s.channels;
  const float* d = s.delta.data() + static_cast<std::size_t>(i) * s.channels;
  for (int c = 0; c < s.channels; ++c) out[c] = a[c] + u * d[c];
}

int subject_index(std::string_view topic) {
  int v = 0, mul = 1;
  for (std::size_t i = topic.size();
       i > 0 && std::isdigit(static_cast<unsigned char>(topic[i - 1])); --i, mul *= 10)
    v += (topic[i - 1] - '0') * mul;
  return v;
}

// The CPU time a process has used so far, all its threads, in clock ticks
// (/proc/PID/stat's utime and stime); -1 when it cannot be read.
struct CpuTicks {
  long long user = -1, sys = -1;
};
CpuTicks cpu_ticks(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string all;
  std::getline(f, all);
  // The command name (field 2) is in parentheses and may hold spaces: the
  // fields are counted from its closing one. utime and stime are fields 14, 15.
  const std::size_t close = all.rfind(')');
  CpuTicks t;
  if (close == std::string::npos) return t;
  std::istringstream rest(all.substr(close + 1));
  std::string skip;
  for (int field = 3; field < 14 && rest >> skip; ++field) {
  }
  long long user = 0, sys = 0;
  if (rest >> user >> sys) t = CpuTicks{user, sys};
  return t;
}

// ---------------------------------------------------------------------------
// One phase.

struct PhaseResult {
  std::string target;
  bool flat = false;
  int subjects = 0;
  double seconds = 0;
  std::uint64_t sent = 0, received = 0, reordered = 0;
  std::int64_t lost = 0;
  double fps = 0;
  double p50 = 0, p99 = 0, p999 = 0, max = 0;
  long rss_start_kb = -1, rss_end_kb = -1, rss_min_kb = -1, rss_max_kb = -1;
  // The target's CPU time over the measured window (every thread), per
  // frame delivered in it; -1 when unknown. Throughput on a saturated host
  // follows what every process spends a frame, and the user part of it does
  // not depend on what the host's system calls cost (docs/BENCHMARKS.md).
  double user_ns = -1, sys_ns = -1;
  std::string daemon;  // restyled's own counters
  bool ok = true;
  std::string error;
};

double percentile(std::vector<std::int32_t>& v, double q) {
  if (v.empty()) return 0;
  const std::size_t k =
      std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(q * v.size())) - 1);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

struct Receiver {
  // Written by the receiving thread.
  std::atomic<std::uint64_t> received{0};  // every frame
  std::atomic<std::uint64_t> subjects_seen{0};
  std::atomic<bool> stop{false};
  std::atomic<bool> waiting{false};
  std::mutex mutex;
  std::condition_variable cv;
  // Read after the thread has been joined.
  std::uint64_t measured = 0, reordered = 0;
  std::vector<std::int32_t> latency_us;
  std::atomic<std::int64_t> window_start_us{INT64_MAX}, window_end_us{INT64_MAX};
};

void receive(zmq::context_t& ctx, const std::string& endpoint, int hwm, int subjects,
             std::uint64_t window, Receiver& r) {
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::rcvhwm, hwm);
  sub.set(zmq::sockopt::subscribe, io::kFrameTopic);
  sub.connect(endpoint);
  zmq::message_t topic, payload;
  v1::Frame f;
  std::vector<std::uint64_t> last(static_cast<std::size_t>(subjects), 0);
  std::uint64_t seen = 0;
  r.latency_us.reserve(4'000'000);
  zmq::pollitem_t item{sub.handle(), 0, ZMQ_POLLIN, 0};
  while (!r.stop.load(std::memory_order_relaxed)) {
    zmq::poll(&item, 1, std::chrono::milliseconds(20));
    if (!(item.revents & ZMQ_POLLIN)) continue;
    for (int n = 0; n < 512; ++n) {
      if (io::recv_envelope(sub, topic, payload) == 0) break;
      const std::int64_t now = wall_us();
      if (!f.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) continue;
      const int k = subject_index(topic.to_string_view());
      if (k < 0 || k >= subjects) continue;
      auto& prev = last[static_cast<std::size_t>(k)];
      if (prev == 0) r.subjects_seen.store(++seen, std::memory_order_relaxed);
      if (f.frame_number() <= prev) ++r.reordered;
      prev = std::max(prev, f.frame_number());
      const std::int64_t t = f.capture_time_us();
      if (t >= r.window_start_us.load(std::memory_order_relaxed) &&
          t < r.window_end_us.load(std::memory_order_relaxed)) {
        ++r.measured;
        r.latency_us.push_back(
            static_cast<std::int32_t>(std::min<std::int64_t>(now - t, INT32_MAX)));
      }
      r.received.fetch_add(1, std::memory_order_release);
    }
    if (r.waiting.load(std::memory_order_acquire)) {
      std::lock_guard<std::mutex> lock(r.mutex);
      r.cv.notify_one();
    }
    (void)window;
  }
}

std::string daemon_stats(zmq::context_t& ctx, const std::string& endpoint) {
  zmq::socket_t req(ctx, zmq::socket_type::req);
  req.set(zmq::sockopt::linger, 0);
  req.connect(endpoint);
  v1::ControlRequest q;
  q.set_version(io::kStreamProtocolVersion);
  q.mutable_stats();
  const std::string bytes = q.SerializeAsString();
  req.send(zmq::buffer(bytes), zmq::send_flags::none);
  zmq::pollitem_t item{req.handle(), 0, ZMQ_POLLIN, 0};
  zmq::poll(&item, 1, std::chrono::milliseconds(3000));
  zmq::message_t msg;
  if (!(item.revents & ZMQ_POLLIN) || !req.recv(msg, zmq::recv_flags::none)) return "stats=none";
  v1::ControlReply reply;
  if (!reply.ParseFromArray(msg.data(), static_cast<int>(msg.size()))) return "stats=bad";
  const v1::Stats& s = reply.stats();
  std::ostringstream o;
  o << "daemon_in=" << s.frames_in() << " daemon_out=" << s.frames_out()
    << " restyled=" << s.frames_restyled() << " passed=" << s.frames_passed_through()
    << " dropped=" << s.frames_dropped()
    << " own_messages=" << s.frames_sent_own_message();  // frames not in a send buffer
  std::string reasons;
  for (const auto& rc : s.passed_through())
    reasons += (reasons.empty() ? "" : ",") + rc.reason() + ":" + std::to_string(rc.count());
  if (!reasons.empty()) o << " pass_reasons=" << reasons;
  o << " daemon_processing_p50_us=" << s.processing().p50_us()
    << " daemon_processing_p99_us=" << s.processing().p99_us()
    << " daemon_capture_to_publish_p50_us=" << s.capture_to_publish().p50_us()
    << " daemon_capture_to_publish_p99_us=" << s.capture_to_publish().p99_us();
  return o.str();
}

PhaseResult run_phase(const Options& opt, const Source& src, const std::string& model_path,
                      const std::string& target, bool flat, int round) {
  PhaseResult res;
  res.target = target;
  res.flat = flat;
  res.subjects = flat ? (opt.flat_subjects > 0 ? opt.flat_subjects : opt.subjects) : opt.subjects;
  res.seconds = flat ? opt.flat_seconds : opt.seconds;
  const int n = res.subjects;
  const int in_port = test::free_loopback_port();
  const int out_port = test::free_loopback_port({in_port});
  const int ctl_port = test::free_loopback_port({in_port, out_port});

  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.set(zmq::sockopt::sndhwm, 1'000'000);  // the source never drops: losses are downstream
  pub.bind(tcp(in_port));

  std::vector<std::string> args;
  const std::string hwm = std::to_string(opt.hwm);
  if (target == "restyled") {
    args = {opt.restyled,
            "--model",
            model_path,
            "--sub",
            tcp(in_port),
            "--pub",
            tcp(out_port),
            "--control",
            tcp(ctl_port),
            "--style",
            "elderly",
            "--max-subjects",
            std::to_string(std::max(32, n + 8)),
            "--sub-hwm",
            hwm,
            "--pub-hwm",
            hwm,
            "--log-level",
            "warn"};
  } else {
    args = {opt.forwarder,
            "--sub",
            tcp(in_port),
            "--pub",
            tcp(out_port),
            "--sub-hwm",
            hwm,
            "--pub-hwm",
            hwm,
            "--send-batch",
            std::to_string(opt.forwarder_send_batch)};
  }
  const std::string log = opt.work_dir + "/" + target + "-" + (flat ? "flat" : "paced") + "-" +
                          std::to_string(round) + ".log";
  ChildGuard child;
  child.pid = spawn(args, log);

  Receiver r;
  std::thread rx([&] {
    try {
      receive(ctx, tcp(out_port), opt.hwm, n, static_cast<std::uint64_t>(opt.window), r);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "load: receiver: %s\n", e.what());
    }
  });
  struct Joiner {
    Receiver& r;
    std::thread& t;
    ~Joiner() {
      r.stop = true;
      if (t.joinable()) t.join();
    }
  } joiner{r, rx};

  v1::Frame f;
  f.set_version(io::kStreamProtocolVersion);
  f.set_skeleton_id(src.layout_id);
  f.mutable_channels()->Resize(src.channels, 0.0f);
  std::string buffer;
  std::vector<std::uint64_t> frame_number(static_cast<std::size_t>(n), 0);
  const std::int64_t t_origin = wall_us();
  std::uint64_t sent_total = 0, sent_measured = 0;
  std::int64_t measure_start = INT64_MAX, measure_end = INT64_MAX;

  const auto send_skeleton = [&](int k) {
    io::send_envelope(pub, src.skeleton_topics[static_cast<std::size_t>(k)],
                      src.skeleton_payloads[static_cast<std::size_t>(k)]);
  };
  const auto send_frame = [&](int k) {
    const auto i = static_cast<std::size_t>(k);
    f.set_subject(src.names[i]);
    f.set_frame_number(++frame_number[i]);
    const std::int64_t t = wall_us();
    f.set_capture_time_us(t);
    // Every subject is at its own point of the walk.
    pose_at(src, static_cast<double>(t - t_origin) + 37'000.0 * k,
            f.mutable_channels()->mutable_data());
    io::serialize_into(f, buffer);
    io::send_envelope(pub, src.frame_topics[i], buffer);
    ++sent_total;
    if (t >= measure_start && t < measure_end) ++sent_measured;
  };

  // Connect: skeletons and a frame of every subject every 100 ms until
  // frames come out of the target.
  {
    const auto deadline = SteadyClock::now() + std::chrono::seconds(15);
    while (r.subjects_seen.load() < static_cast<std::uint64_t>(n) && !g_stop) {
      if (SteadyClock::now() > deadline) {
        res.ok = false;
        res.error = "no frames came out of " + target + " (see " + log + ")";
        return res;
      }
      for (int k = 0; k < n; ++k) send_skeleton(k);
      for (int k = 0; k < n; ++k) send_frame(k);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }

  // Let what the connection phase sent come out (or be lost) before the
  // flat phase counts frames in flight.
  {
    std::uint64_t last = r.received.load();
    auto quiet_since = SteadyClock::now();
    while (SteadyClock::now() - quiet_since < std::chrono::milliseconds(300)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      const std::uint64_t now = r.received.load();
      if (now != last) {
        last = now;
        quiet_since = SteadyClock::now();
      }
    }
  }
  const std::uint64_t sent_before = sent_total, received_before = r.received.load();
  const auto in_flight = [&] {
    return (sent_total - sent_before) -
           (r.received.load(std::memory_order_acquire) - received_before);
  };
  const std::int64_t t0 = wall_us();
  measure_start = t0 + static_cast<std::int64_t>(opt.warmup_s * 1e6);
  measure_end = measure_start + static_cast<std::int64_t>(res.seconds * 1e6);
  r.window_start_us = measure_start;
  r.window_end_us = measure_end;
  long rss_next = measure_start;
  CpuTicks cpu_start, cpu_end;
  std::int64_t cpu_start_us = 0, cpu_end_us = 0;
  const auto sample_rss = [&](std::int64_t now) {
    if (now < rss_next || now >= measure_end) return;
    if (rss_next == measure_start) {
      cpu_start = cpu_ticks(child.pid);
      cpu_start_us = wall_us();
    }
    rss_next += 1'000'000;
    const long kb = rss_kb(child.pid);
    if (res.rss_start_kb < 0) res.rss_start_kb = kb;
    res.rss_end_kb = kb;
    res.rss_min_kb = res.rss_min_kb < 0 ? kb : std::min(res.rss_min_kb, kb);
    res.rss_max_kb = std::max(res.rss_max_kb, kb);
  };

  if (flat) {
    std::int64_t next_skeletons = t0 + 1'000'000;
    int k = 0;
    const std::uint64_t window = static_cast<std::uint64_t>(opt.window);
    while (!g_stop) {
      const std::int64_t now = wall_us();
      if (now >= measure_end) break;
      sample_rss(now);
      if (now >= next_skeletons) {  // the protocol's once-a-second repeat
        for (int j = 0; j < n; ++j) send_skeleton(j);
        next_skeletons += 1'000'000;
      }
      // Up to 64 frames, then look at the clock again.
      for (int b = 0; b < 64; ++b) {
        if (in_flight() >= window) {
          r.waiting.store(true, std::memory_order_release);
          std::unique_lock<std::mutex> lock(r.mutex);
          r.cv.wait_for(lock, std::chrono::milliseconds(5),
                        [&] { return in_flight() < window * 3 / 4; });
          r.waiting.store(false, std::memory_order_release);
          break;
        }
        send_frame(k);
        if (++k == n) k = 0;
      }
    }
  } else {
    // Message m goes out at t0 + m / (n R) (spread) or with its whole
    // capture instant t0 + floor(m / n) / R (burst).
    const double period_us = 1e6 / opt.rate_hz;
    const bool burst = opt.pacing == "burst";
    const int skeleton_every = std::max(1, static_cast<int>(std::lround(opt.rate_hz)));
    for (std::uint64_t m = 0; !g_stop; ++m) {
      const double due = burst ? static_cast<double>(m / static_cast<std::uint64_t>(n)) * period_us
                               : static_cast<double>(m) * period_us / n;
      const std::int64_t at = t0 + static_cast<std::int64_t>(due);
      if (at >= measure_end) break;
      std::int64_t now = wall_us();
      sample_rss(now);
      if (now < at) {
        std::this_thread::sleep_for(std::chrono::microseconds(at - now));
      }
      const int k = static_cast<int>(m % static_cast<std::uint64_t>(n));
      if (frame_number[static_cast<std::size_t>(k)] % skeleton_every == 0) send_skeleton(k);
      send_frame(k);
    }
  }

  if (cpu_start_us != 0) {
    cpu_end = cpu_ticks(child.pid);
    cpu_end_us = wall_us();
  }

  // Drain: wait until everything sent has come out, or nothing more comes.
  {
    std::uint64_t last = r.received.load();
    auto quiet_since = SteadyClock::now();
    while (r.received.load() - received_before < sent_total - sent_before &&
           SteadyClock::now() - quiet_since < std::chrono::milliseconds(1500)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      const std::uint64_t now = r.received.load();
      if (now != last) {
        last = now;
        quiet_since = SteadyClock::now();
      }
    }
  }
  if (target == "restyled") res.daemon = daemon_stats(ctx, tcp(ctl_port));
  r.stop = true;
  rx.join();
  const int status = stop_child(child.pid);
  child.pid = -1;
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    std::fprintf(stderr, "load: %s exited with status %d (log: %s)\n", target.c_str(), status,
                 log.c_str());

  res.sent = sent_measured;
  res.received = r.measured;
  res.lost = static_cast<std::int64_t>(sent_measured) - static_cast<std::int64_t>(r.measured);
  res.reordered = r.reordered;
  res.fps = static_cast<double>(r.measured) / res.seconds;
  if (cpu_start.user >= 0 && cpu_end.user >= 0 && cpu_end_us > cpu_start_us && res.fps > 0) {
    // Ticks to ns, over the frames delivered in the same span of time.
    const double ns_per_tick = 1e9 / static_cast<double>(::sysconf(_SC_CLK_TCK));
    const double frames = res.fps * static_cast<double>(cpu_end_us - cpu_start_us) / 1e6;
    res.user_ns = static_cast<double>(cpu_end.user - cpu_start.user) * ns_per_tick / frames;
    res.sys_ns = static_cast<double>(cpu_end.sys - cpu_start.sys) * ns_per_tick / frames;
  }
  res.p50 = percentile(r.latency_us, 0.5);
  res.p99 = percentile(r.latency_us, 0.99);
  res.p999 = percentile(r.latency_us, 0.999);
  res.max = r.latency_us.empty() ? 0 : *std::max_element(r.latency_us.begin(), r.latency_us.end());
  return res;
}

void print(const PhaseResult& p, int round, const Options& opt) {
  std::printf(
      "phase round=%d target=%s mode=%s subjects=%d rate=%s seconds=%.1f sent=%llu "
      "delivered=%llu frames_per_s=%.0f lost=%lld reordered=%llu p50_us=%.0f p99_us=%.0f "
      "p999_us=%.0f max_us=%.0f rss_kb_start=%ld rss_kb_end=%ld rss_kb_min=%ld "
      "rss_kb_max=%ld cpu_user_ns_per_frame=%.0f cpu_sys_ns_per_frame=%.0f%s%s\n",
      round, p.target.c_str(), p.flat ? "flat" : "paced", p.subjects,
      p.flat ? ("flat_window_" + std::to_string(opt.window)).c_str()
             : (std::to_string(static_cast<int>(opt.rate_hz)) + "hz_" + opt.pacing).c_str(),
      p.seconds, static_cast<unsigned long long>(p.sent),
      static_cast<unsigned long long>(p.received), p.fps, static_cast<long long>(p.lost),
      static_cast<unsigned long long>(p.reordered), p.p50, p.p99, p.p999, p.max, p.rss_start_kb,
      p.rss_end_kb, p.rss_min_kb, p.rss_max_kb, p.user_ns, p.sys_ns, p.daemon.empty() ? "" : " ",
      p.daemon.c_str());
  std::fflush(stdout);
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : (v[h - 1] + v[h]) / 2;
}

std::string spread(const std::vector<double>& v, const char* fmt) {
  if (v.empty()) return "n/a";
  char b[128];
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  std::string m, l, h;
  std::snprintf(b, sizeof b, fmt, median(v));
  m = b;
  std::snprintf(b, sizeof b, fmt, *lo);
  l = b;
  std::snprintf(b, sizeof b, fmt, *hi);
  h = b;
  return m + " [" + l + ".." + h + "]";
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  CLI::App app{
      "load: N subjects through restyled and through the bare forwarder in the same run.\n"
      "Last line: ratio_vs_forwarder=<x.xx> frames_per_s=<n> p99_added_us=<n>",
      "load"};
  app.add_option("--subjects", opt.subjects, "Subjects (paced phase, and flat unless set)")
      ->capture_default_str();
  app.add_option("--rate", opt.rate_hz,
                 "Frames per second per subject in the paced phase; 0 = no paced phase")
      ->capture_default_str();
  app.add_option("--seconds", opt.seconds, "Measured seconds of each paced phase")
      ->capture_default_str();
  app.add_option("--flat-seconds", opt.flat_seconds,
                 "Measured seconds of each flat-out phase; 0 = no flat phase")
      ->capture_default_str();
  app.add_option("--flat-subjects", opt.flat_subjects,
                 "Subjects in the flat phase (0 = --subjects)")
      ->capture_default_str();
  app.add_option("--warmup", opt.warmup_s, "Seconds sent before measuring, every phase")
      ->capture_default_str();
  app.add_option("--rounds", opt.rounds, "Rounds (forwarder and restyled in each)")
      ->capture_default_str();
  app.add_option("--window", opt.window, "Flat phase: most frames in flight")
      ->capture_default_str();
  app.add_option("--hwm", opt.hwm, "High-water marks of the target's sockets and the receiver")
      ->capture_default_str();
  app.add_option("--pacing", opt.pacing, "spread or burst")
      ->capture_default_str()
      ->check(CLI::IsMember({"spread", "burst"}));
  app.add_option("--model", opt.model, "Style library for restyled (default: trained here)");
  app.add_option("--restyled", opt.restyled, "restyled executable")->capture_default_str();
  app.add_option("--forwarder", opt.forwarder, "forwarder executable")->capture_default_str();
  app.add_option("--only", opt.only, "Run one target only (profiling)")
      ->check(CLI::IsMember({"restyled", "forwarder"}));
  app.add_flag("--keep-logs", opt.keep_logs, "Keep the work folder with the children's logs");
  app.add_option("--forwarder-send-batch", opt.forwarder_send_batch,
                 "The forwarder holds up to N messages and sends them together, as restyled "
                 "does (1 = each at once, the baseline)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  app.add_option("--child-rt-priority", opt.child_rt_priority,
                 "Run both targets (restyled and the forwarder alike) SCHED_FIFO at this "
                 "priority, 1-99 (needs root or CAP_SYS_NICE); 0 = normal scheduling")
      ->check(CLI::Range(0, 99))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  g_child_rt_priority = opt.child_rt_priority;
  if (opt.subjects < 1 || opt.rounds < 1 || opt.window < 1 || opt.hwm < 1 ||
      (opt.rate_hz <= 0 && opt.flat_seconds <= 0)) {
    std::fprintf(stderr, "load: nothing to run with these options\n");
    return 2;
  }
  if (opt.window * 2 > opt.hwm)
    std::fprintf(stderr, "load: warning: --window %d is above hwm/2; losses may be the window's\n",
                 opt.window);

  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::atexit(stop_all_children);
  ::prctl(PR_SET_TIMERSLACK, 1UL);  // the paced sends sleep to the microsecond

  char tmpl[] = "/tmp/restyle-load-XXXXXX";
  if (!::mkdtemp(tmpl)) {
    std::fprintf(stderr, "load: cannot make a temporary folder\n");
    return 1;
  }
  opt.work_dir = tmpl;
  int rc = 0;
  try {
    std::string model_path = opt.model;
    if (model_path.empty()) {
      model_path = opt.work_dir + "/bench.rslib";
      io::save_library(model_path, bench::bandai_library(10));
    }
    const int max_subjects = std::max(opt.subjects, opt.flat_subjects);
    const Source src = make_source(max_subjects);
    std::printf("load: work folder %s, %d channels per frame, model %s\n", opt.work_dir.c_str(),
                src.channels, model_path.c_str());

    std::vector<double> fwd_fps, rs_fps, ratio, fwd_p99, rs_p99, added, lost_flat, lost_paced;
    std::vector<double> fwd_p50, rs_p50, fwd_p999, rs_p999;
    // Flat phases: CPU a frame (user + system) of each, and restyled's user
    // CPU a frame over the forwarder's in the same round.
    std::vector<double> fwd_cpu, rs_cpu, user_added;
    for (int round = 1; round <= opt.rounds && !g_stop; ++round) {
      std::vector<std::string> order = {"forwarder", "restyled"};
      if (round % 2 == 0) std::swap(order[0], order[1]);
      if (!opt.only.empty()) order = {opt.only};
      for (bool flat : {true, false}) {
        if (flat && opt.flat_seconds <= 0) continue;
        if (!flat && opt.rate_hz <= 0) continue;
        PhaseResult fwd, rs;
        for (const std::string& t : order) {
          PhaseResult p = run_phase(opt, src, model_path, t, flat, round);
          if (!p.ok) throw std::runtime_error(p.error);
          print(p, round, opt);
          (t == "restyled" ? rs : fwd) = p;
        }
        if (!opt.only.empty()) continue;
        if (flat) {
          fwd_fps.push_back(fwd.fps);
          rs_fps.push_back(rs.fps);
          ratio.push_back(rs.fps / fwd.fps);
          lost_flat.push_back(static_cast<double>(rs.lost));
          if (fwd.user_ns >= 0 && rs.user_ns >= 0) {
            fwd_cpu.push_back(fwd.user_ns + fwd.sys_ns);
            rs_cpu.push_back(rs.user_ns + rs.sys_ns);
            user_added.push_back(rs.user_ns - fwd.user_ns);
          }
        } else {
          fwd_p50.push_back(fwd.p50);
          rs_p50.push_back(rs.p50);
          fwd_p99.push_back(fwd.p99);
          rs_p99.push_back(rs.p99);
          fwd_p999.push_back(fwd.p999);
          rs_p999.push_back(rs.p999);
          added.push_back(rs.p99 - fwd.p99);
          lost_paced.push_back(static_cast<double>(rs.lost));
          if (opt.flat_seconds <= 0) ratio.push_back(rs.fps / fwd.fps), rs_fps.push_back(rs.fps);
        }
      }
    }
    if (!ratio.empty() || !added.empty()) {
      std::printf("summary rounds=%zu (median [min..max])\n", std::max(ratio.size(), added.size()));
      if (!fwd_fps.empty())
        std::printf(
            "summary flat forwarder_frames_per_s=%s restyled_frames_per_s=%s ratio=%s "
            "restyled_lost=%s\n",
            spread(fwd_fps, "%.0f").c_str(), spread(rs_fps, "%.0f").c_str(),
            spread(ratio, "%.3f").c_str(), spread(lost_flat, "%.0f").c_str());
      if (!fwd_cpu.empty())
        std::printf(
            "summary flat_cpu forwarder_cpu_ns_per_frame=%s restyled_cpu_ns_per_frame=%s "
            "user_ns_added=%s\n",
            spread(fwd_cpu, "%.0f").c_str(), spread(rs_cpu, "%.0f").c_str(),
            spread(user_added, "%.0f").c_str());
      if (!added.empty())
        std::printf(
            "summary paced forwarder_p50_us=%s restyled_p50_us=%s forwarder_p99_us=%s "
            "restyled_p99_us=%s p99_added_us=%s forwarder_p999_us=%s restyled_p999_us=%s "
            "restyled_lost=%s\n",
            spread(fwd_p50, "%.0f").c_str(), spread(rs_p50, "%.0f").c_str(),
            spread(fwd_p99, "%.0f").c_str(), spread(rs_p99, "%.0f").c_str(),
            spread(added, "%.0f").c_str(), spread(fwd_p999, "%.0f").c_str(),
            spread(rs_p999, "%.0f").c_str(), spread(lost_paced, "%.0f").c_str());
      std::printf("ratio_vs_forwarder=%.2f frames_per_s=%.0f p99_added_us=%.0f\n", median(ratio),
                  median(rs_fps), added.empty() ? 0.0 : median(added));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "load: %s\n", e.what());
    rc = 1;
  }
  stop_all_children();
  if (!opt.keep_logs && rc == 0) {
    const std::string cmd = "rm -rf '" + opt.work_dir + "'";
    (void)std::system(cmd.c_str());
  } else if (rc != 0) {
    std::fprintf(stderr, "load: logs kept in %s\n", opt.work_dir.c_str());
  }
  return g_stop ? 130 : rc;
}
