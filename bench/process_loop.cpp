// SPDX-License-Identifier: MIT
// restyle_process_loop [bandai|cmu] [FRAMES] [hash|nohash] [FRAME_US]: warms one subject up, then
// runs process() on FRAMES frames of a looping walk between callgrind's start and stop requests, so
// that
//   valgrind --tool=callgrind --instr-atstart=no build-h5/bench/restyle_process_loop bandai 10000
// counts exactly the instructions of those frames (scripts/bench divides).
// Without valgrind it prints wall time per frame and the allocations counted.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "alloc_count.hpp"
#include "bench_support.hpp"
#include "restyle/core/live_filter.hpp"
#include "restyle/core/resample.hpp"

#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#else
#define CALLGRIND_START_INSTRUMENTATION
#define CALLGRIND_STOP_INSTRUMENTATION
#endif

int main(int argc, char** argv) {
  using namespace restyle;
  const std::string which = argc > 1 ? argv[1] : "bandai";
  const long frames = argc > 2 ? std::atol(argv[2]) : 10000;
  // "hash" hashes every output (slower): to show that an optimisation changed no bit.
  const bool check = argc > 3 && std::string(argv[3]) == "hash";
  // The interval between one subject's frames: the clip's own (33,333 us Bandai, 8,333 us
  // CMU) unless given, e.g. 4000 for a subject of the load generator's flat-out phase at
  // 1000 subjects (pose matching then comes due on about one frame in six).
  const long frame_us_arg = argc > 4 ? std::atol(argv[4]) : 0;
  if ((which != "bandai" && which != "cmu") || frames <= 0 || frame_us_arg < 0) {
    std::fprintf(stderr,
                 "usage: restyle_process_loop [bandai|cmu] [FRAMES] [hash|nohash] [FRAME_US]\n");
    return 2;
  }
  const bool bandai = which == "bandai";
  const StyleLibrary lib = bandai ? bench::bandai_library() : bench::cmu_library();
  const LiveModel model = LiveModel::compile(lib);
  Motion walk = bandai ? bench::bandai_walk(10, 0.2, 7)
                       : bench::cmu_gait(10, 120, 32.0 / 30.0 * 1.05, 1.0, 0.13);
  // At another interval the walk is resampled to it, so that it keeps its pace.
  const std::int64_t clip_us = bandai ? 33333 : 8333;
  if (frame_us_arg > 0 && frame_us_arg != clip_us)
    walk = resample(walk, static_cast<double>(frame_us_arg) * 1e-6);
  const std::vector<float> clip = bench::float_frames(walk);
  const int channels = walk.channel_count(), count = walk.frame_count();
  const std::int64_t frame_us = frame_us_arg > 0 ? frame_us_arg : clip_us;
  SubjectState s = make_subject_state(model);
  set_style(model, s, "elderly", 1.0f, 0.0f);
  std::vector<float> out(static_cast<std::size_t>(channels));
  std::int64_t t = 1'700'000'000'000'000;
  int i = 0;
  long restyled = 0;
  std::uint64_t hash = 1469598103934665603ull;  // FNV-1a of every output bit: a change shows
  const auto step = [&] {
    const FrameResult r =
        process(model, s, t, clip.data() + static_cast<std::size_t>(i) * channels, out.data());
    restyled += r.status == FrameStatus::kRestyled ? 1 : 0;
    t += frame_us;
    if (++i == count) i = 0;
    if (!check) return;
    const auto* bytes = reinterpret_cast<const unsigned char*>(out.data());
    for (std::size_t b = 0; b < out.size() * sizeof(float); ++b)
      hash = (hash ^ bytes[b]) * 1099511628211ull;
  };
  for (int w = 0; w < 2 * count; ++w) step();
  restyled = 0;
  const std::uint64_t a0 = bench::allocations();
  const auto t0 = std::chrono::steady_clock::now();
  CALLGRIND_START_INSTRUMENTATION;
  for (long n = 0; n < frames; ++n) step();
  CALLGRIND_STOP_INSTRUMENTATION;
  const auto t1 = std::chrono::steady_clock::now();
  const double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / frames;
  // Without "hash" no output was hashed: print "none", not the FNV basis, which would read as
  // a hash of the output and match every other run's.
  char hash_text[17] = "none";
  if (check)
    std::snprintf(hash_text, sizeof hash_text, "%016llx", static_cast<unsigned long long>(hash));
  std::printf(
      "skeleton=%s channels=%d frames=%ld ns_per_frame=%.1f allocations=%llu restyled=%ld "
      "output_hash=%s\n",
      which.c_str(), channels, frames, ns,
      static_cast<unsigned long long>(bench::allocations() - a0), restyled, hash_text);
  return 0;
}
