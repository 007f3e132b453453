// SPDX-License-Identifier: MIT
// restyle_daemon_loop [FRAMES] [SUBJECTS] [WARM] [FRAME_US]: restyled's frame path without sockets
// on the input side. A Daemon (model trained on synthetic Bandai-like takes,
// style elderly) is fed skeletons and then frames through
// Daemon::handle_input(topic, payload) -- decode, lookup, checks, process(),
// stats, encode and the send on its XPUB (no subscriber) -- FRAMES frames
// round-robin over SUBJECTS subjects between callgrind's start and stop
// requests:
//   valgrind --tool=callgrind --instr-atstart=no build-h7/bench/restyle_daemon_loop 2000
// totals / FRAMES = instructions per frame of the whole daemon frame path.
// Without valgrind it prints wall ns per frame. The payloads are built before
// the loop; handle_input's own copy of topic and payload is counted.
// FRAME_US (default 33333, 30 Hz) spaces each subject's capture times: the
// flat-out load phase gives each of 1000 subjects about 600 Hz (1667 us),
// where pose matching runs on about one frame in 13 (match_hz).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "bench_support.hpp"
#include "restyle/core/angles.hpp"
#include "restyle/daemon/daemon.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/stream.hpp"

#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#else
#define CALLGRIND_START_INSTRUMENTATION
#define CALLGRIND_STOP_INSTRUMENTATION
#endif

int main(int argc, char** argv) {
  using namespace restyle;
  const long frames = argc > 1 ? std::atol(argv[1]) : 10000;
  const int subjects = argc > 2 ? std::atoi(argv[2]) : 100;
  const long frame_us = argc > 4 ? std::atol(argv[4]) : 33333;
  if (frames <= 0 || subjects <= 0 || frame_us <= 0) {
    std::fprintf(stderr,
                 "usage: restyle_daemon_loop [FRAMES] [SUBJECTS] [WARM_FRAMES_PER_SUBJECT] "
                 "[FRAME_US]\n");
    return 2;
  }
  char tmpl[] = "/tmp/restyle-daemon-loop-XXXXXX";
  if (!::mkdtemp(tmpl)) return 1;
  const std::string model_path = std::string(tmpl) + "/bench.rslib";
  io::save_library(model_path, bench::bandai_library(10));
  const Motion walk = bench::bandai_walk(10, 0.2, 7);
  const std::vector<float> clip = bench::float_frames(walk);
  const int channels = walk.channel_count(), count = walk.frame_count();

  daemon::DaemonConfig cfg;
  cfg.model_path = model_path;
  cfg.sub_endpoints = {"inproc://restyle-daemon-loop-nothing"};
  cfg.pub_endpoint = "inproc://restyle-daemon-loop-out";
  cfg.control_endpoint = "inproc://restyle-daemon-loop-control";
  cfg.style = "elderly";
  cfg.max_subjects = subjects + 8;
  daemon::Daemon d(cfg);

  std::vector<std::string> names, frame_topics;
  v1::SkeletonUpdate u;
  u.set_version(io::kStreamProtocolVersion);
  io::skeleton_to_proto(walk.skeleton, u.mutable_skeleton());
  u.set_nominal_frame_rate_hz(30);
  for (int k = 0; k < subjects; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "performer-%04d", k);
    names.emplace_back(name);
    frame_topics.push_back(io::frame_topic(name));
    u.set_subject(name);
    d.handle_input(io::skeleton_topic(name), u.SerializeAsString());
  }
  // Every payload of the run, built in advance (subject k is at its own point of the clip).
  // Warm-up frames per subject before the counted loop (default two passes of the clip).
  const long warm = (argc > 3 ? std::atol(argv[3]) : 2L * count) * subjects;
  std::vector<std::string> payloads;
  v1::Frame f;
  f.set_version(io::kStreamProtocolVersion);
  f.set_skeleton_id(walk.skeleton.layout_id());
  f.mutable_channels()->Resize(channels, 0.0f);
  const long total = warm + frames;
  // Payloads repeat every `count` frames per subject; frame numbers and times
  // must increase, so build each one just before use, outside the counted region.
  const std::int64_t t_origin = 1'700'000'000'000'000;
  std::string buffer;
  auto make = [&](long n, int& k) {
    k = static_cast<int>(n % subjects);
    const long step = n / subjects;
    f.set_subject(names[static_cast<std::size_t>(k)]);
    f.set_frame_number(static_cast<std::uint64_t>(step + 1));
    f.set_capture_time_us(t_origin + step * frame_us);
    const int i = static_cast<int>((step + 7 * k) % count);
    std::copy(clip.begin() + static_cast<long>(i) * channels,
              clip.begin() + static_cast<long>(i + 1) * channels,
              f.mutable_channels()->mutable_data());
    io::serialize_into(f, buffer);
  };
  int k = 0;
  for (long n = 0; n < warm; ++n) {
    make(n, k);
    d.handle_input(frame_topics[static_cast<std::size_t>(k)], buffer);
  }
  payloads.reserve(static_cast<std::size_t>(frames));
  std::vector<int> who(static_cast<std::size_t>(frames));
  for (long n = 0; n < frames; ++n) {
    make(warm + n, who[static_cast<std::size_t>(n)]);
    payloads.push_back(buffer);
  }
  const auto cpu_ns = [] {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e9 + static_cast<double>(ts.tv_nsec);
  };
  const double c0 = cpu_ns();
  const auto t0 = std::chrono::steady_clock::now();
  CALLGRIND_START_INSTRUMENTATION;
  for (long n = 0; n < frames; ++n)
    d.handle_input(frame_topics[static_cast<std::size_t>(who[static_cast<std::size_t>(n)])],
                   payloads[static_cast<std::size_t>(n)]);
  CALLGRIND_STOP_INSTRUMENTATION;
  const auto t1 = std::chrono::steady_clock::now();
  const double c1 = cpu_ns();
  (void)total;
  std::printf("frames=%ld subjects=%d frame_us=%ld wall_ns_per_frame=%.1f cpu_ns_per_frame=%.1f\n",
              frames, subjects, frame_us,
              std::chrono::duration<double, std::nano>(t1 - t0).count() / frames,
              (c1 - c0) / frames);
  std::remove(model_path.c_str());
  ::rmdir(tmpl);
  return 0;
}
