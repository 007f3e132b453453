// SPDX-License-Identifier: MIT
// restyle-replay's pacing, measured: a clip of 600 frames played at 20 Hz
// (speed 1) over loopback TCP to a subscriber on another thread, several
// runs. Per run: how late each frame left the player after its slot on the
// absolute schedule (start + k·dt), how late it arrived at the subscriber,
// and the drift at the end (the last frame's lateness: with an absolute
// schedule, lateness does not accumulate). docs/BENCHMARKS.md, "Replay pacing".
//
//   restyle_pacing [--runs N] [--frames N] [--rate HZ]
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "restyle/core/synth.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/player.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

struct Run {
  double send_median_ms, send_p99_ms, send_max_ms;
  double recv_median_ms, recv_p99_ms;
  double drift_send_ms, drift_recv_ms;  // the last frame's lateness, sent and received
  std::size_t late, frames;
};

std::string machine() {
  std::string cpu = "unknown CPU";
  std::ifstream info("/proc/cpuinfo");
  for (std::string line; std::getline(info, line);)
    if (line.rfind("model name", 0) == 0) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  utsname u{};
  uname(&u);
  double load[3] = {0, 0, 0};
  if (getloadavg(load, 3) < 0) load[0] = -1;
  char b[512];
  std::snprintf(b, sizeof b, "%s, %ld cores online, Linux %s, load average %.2f at start",
                cpu.c_str(), sysconf(_SC_NPROCESSORS_ONLN), u.release, load[0]);
  return b;
}

Run run_once(const std::string& clip, std::size_t frames, double rate_hz) {
  restyle::replay::PlayOptions o;
  o.files = {clip};
  o.pub_endpoint = "tcp://127.0.0.1:*";
  o.rate_hz = rate_hz;
  o.speed = 1;
  o.wait_subscribers = 1;
  restyle::replay::Player player(o);

  // The subscriber: the steady-clock arrival of every frame, by frame number.
  std::vector<Clock::time_point> arrival(frames);
  std::atomic<bool> ready{false};
  std::thread consumer([&] {
    zmq::context_t ctx{1};
    zmq::socket_t sub{ctx, zmq::socket_type::sub};
    sub.set(zmq::sockopt::linger, 0);
    sub.set(zmq::sockopt::rcvhwm, 0);
    sub.set(zmq::sockopt::subscribe, "");
    sub.connect(player.endpoint());
    ready = true;
    zmq::message_t topic, payload;
    restyle::v1::Frame f;
    zmq::pollitem_t item{sub.handle(), 0, ZMQ_POLLIN, 0};
    while (true) {
      if (zmq::poll(&item, 1, std::chrono::milliseconds(5000)) <= 0) return;  // the player died
      while (restyle::io::recv_envelope(sub, topic, payload) == 2) {
        const auto now = Clock::now();
        const restyle::io::Topic t = restyle::io::parse_topic(topic.to_string_view());
        if (t.kind == restyle::io::TopicKind::kEos) return;
        if (t.kind != restyle::io::TopicKind::kFrame) continue;
        if (f.ParseFromArray(payload.data(), static_cast<int>(payload.size())) &&
            f.frame_number() < frames)
          arrival[f.frame_number()] = now;
      }
    }
  });
  while (!ready) std::this_thread::yield();
  const volatile std::sig_atomic_t never = 0;
  const restyle::replay::PlaySummary sum = player.run(never);
  consumer.join();

  Run r{};
  std::vector<double> send, recv;
  for (std::int64_t l : sum.lateness_us) send.push_back(static_cast<double>(l) / 1000.0);
  const double dt = 1.0 / rate_hz;
  for (std::size_t k = 0; k < frames; ++k) {
    if (arrival[k] == Clock::time_point{}) continue;
    const auto slot =
        sum.start_clock + std::chrono::duration_cast<Clock::duration>(
                              std::chrono::duration<double>(static_cast<double>(k) * dt));
    recv.push_back(std::chrono::duration<double, std::milli>(arrival[k] - slot).count());
  }
  r.frames = sum.lateness_us.size();
  r.late = sum.late_frames;
  r.send_median_ms = quantile(send, 0.5);
  r.send_p99_ms = quantile(send, 0.99);
  r.send_max_ms = send.empty() ? 0 : *std::max_element(send.begin(), send.end());
  r.recv_median_ms = quantile(recv, 0.5);
  r.recv_p99_ms = quantile(recv, 0.99);
  r.drift_send_ms = send.empty() ? 0 : send.back();
  r.drift_recv_ms = recv.empty() ? 0 : recv.back();
  if (recv.size() != frames)
    std::fprintf(stderr, "warning: the subscriber got %zu of %zu frames\n", recv.size(), frames);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 5;
  std::size_t frames = 600;
  double rate_hz = 20;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--runs")
      runs = std::atoi(argv[i + 1]);
    else if (a == "--frames")
      frames = static_cast<std::size_t>(std::atol(argv[i + 1]));
    else if (a == "--rate")
      rate_hz = std::atof(argv[i + 1]);
    else {
      std::fprintf(stderr, "usage: restyle_pacing [--runs N] [--frames N] [--rate HZ]\n");
      return 2;
    }
  }
  if (runs < 1 || frames < 2 || !(rate_hz > 0)) {
    std::fprintf(stderr, "restyle_pacing: --runs >= 1, --frames >= 2, --rate > 0\n");
    return 2;
  }
  // The clip: exactly `frames` frames at the rate (so no resampling happens).
  restyle::SynthOptions s;
  s.fps = rate_hz;
  s.duration_s = static_cast<double>(frames) / rate_hz;
  char dir[] = "/tmp/restyle-pacing-XXXXXX";
  if (!mkdtemp(dir)) return 1;
  const std::string clip = std::string(dir) + "/pacing.bvh";
  restyle::io::write_bvh(clip, restyle::synthesize_gait(s));

  std::printf("restyle_pacing: %zu frames at %g Hz (%.0f s per run), %d runs\n", frames, rate_hz,
              static_cast<double>(frames) / rate_hz, runs);
  std::printf("machine: %s\n", machine().c_str());
  std::printf("%4s %8s %12s %12s %12s %12s %12s %14s %14s\n", "run", "frames", "late>0.1fr",
              "send_p50_ms", "send_p99_ms", "send_max_ms", "recv_p50_ms", "end_drift_ms",
              "end_drift_rx_ms");
  std::vector<Run> all;
  for (int i = 0; i < runs; ++i) {
    const Run r = run_once(clip, frames, rate_hz);
    all.push_back(r);
    std::printf("%4d %8zu %12zu %12.3f %12.3f %12.3f %12.3f %14.3f %14.3f\n", i + 1, r.frames,
                r.late, r.send_median_ms, r.send_p99_ms, r.send_max_ms, r.recv_median_ms,
                r.drift_send_ms, r.drift_recv_ms);
    std::fflush(stdout);
  }
  const auto across = [&](double Run::*field, const char* name) {
    std::vector<double> v;
    for (const Run& r : all) v.push_back(r.*field);
    std::printf("%-26s median %8.3f ms   min %8.3f   max %8.3f\n", name, quantile(v, 0.5),
                *std::min_element(v.begin(), v.end()), *std::max_element(v.begin(), v.end()));
  };
  std::printf("across runs:\n");
  across(&Run::send_median_ms, "send lateness median");
  across(&Run::send_p99_ms, "send lateness p99");
  across(&Run::send_max_ms, "send lateness max");
  across(&Run::recv_median_ms, "arrival lateness median");
  across(&Run::recv_p99_ms, "arrival lateness p99");
  across(&Run::drift_send_ms, "drift at the end (sent)");
  across(&Run::drift_recv_ms, "drift at the end (arrived)");
  std::remove(clip.c_str());
  rmdir(dir);
  return 0;
}
