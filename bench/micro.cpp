// SPDX-License-Identifier: MIT
// Microbenchmarks (issue 5): the live filter's process() per frame on two
// skeletons, protobuf frame decode/encode with reused messages, training one
// style pair, BVH parsing. Run: build-h5/bench/restyle_micro (see bench/README.md).
#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "alloc_count.hpp"
#include "bench_support.hpp"
#include "restyle/core/live_filter.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/frame_wire.hpp"
#include "restyle/io/stream.hpp"

namespace restyle::bench {
namespace {

struct Case {
  StyleLibrary library;
  LiveModel model;
  std::vector<float> frames;  // frames x channels
  int channels = 0;
  int count = 0;
  std::int64_t frame_us = 0;
};

const Case& bandai_case() {
  static const Case c = [] {
    Case k;
    k.library = bandai_library();
    k.model = LiveModel::compile(k.library);
    const Motion walk = bandai_walk(10, 0.2, 7);
    k.frames = float_frames(walk);
    k.channels = walk.channel_count();
    k.count = walk.frame_count();
    k.frame_us = 33333;
    return k;
  }();
  return c;
}

const Case& cmu_case() {
  static const Case c = [] {
    Case k;
    k.library = cmu_library();
    k.model = LiveModel::compile(k.library);
    const Motion walk = cmu_gait(10, 120, 32.0 / 30.0 * 1.05, 1.0, 0.13);
    k.frames = float_frames(walk);
    k.channels = walk.channel_count();
    k.count = walk.frame_count();
    k.frame_us = 8333;
    return k;
  }();
  return c;
}

// The timed part shared by the process() benchmarks: `step` restyles one
// frame and counts it in `restyled`; after the warm-up, frames are timed one
// per iteration, with allocations and the restyled share as counters.
template <typename Step>
void time_frames(benchmark::State& state, Step& step, int& restyled,
                 const std::vector<float>& out) {
  restyled = 0;
  const std::uint64_t a0 = allocations();
  for (auto _ : state) {
    step();
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["allocs_per_frame"] = static_cast<double>(allocations() - a0) / n;
  state.counters["restyled_share"] = restyled / n;
}

// One frame of a subject walking: the clip loops while time runs on, as a
// performer walking for minutes would.
void run_process(benchmark::State& state, const Case& k) {
  SubjectState s = make_subject_state(k.model);
  set_style(k.model, s, "elderly", 1.0f, 0.0f);
  std::vector<float> out(static_cast<std::size_t>(k.channels));
  std::int64_t t = 1'700'000'000'000'000;
  int i = 0;
  int restyled = 0;
  const auto step = [&] {
    const float* in = k.frames.data() + static_cast<std::size_t>(i) * k.channels;
    const FrameResult r = process(k.model, s, t, in, out.data());
    restyled += r.status == FrameStatus::kRestyled ? 1 : 0;
    t += k.frame_us;
    if (++i == k.count) i = 0;
  };
  for (int w = 0; w < 2 * k.count; ++w) step();  // warm: locked on, restyling
  time_frames(state, step, restyled, out);
  state.counters["channels"] = k.channels;
  state.counters["state_bytes"] = static_cast<double>(subject_state_bytes(s));
}

// A thousand subjects, their frames round-robin as a busy daemon sees them:
// each frame's state was last touched a thousand frames ago and has left the
// near caches. Arg 1 prefetches the next subject's state during the current
// frame, as restyled's read-ahead does (prefetch_state); arg 0 does not.
// Against BM_Process_Bandai22 (one hot subject) in the same run this is the
// price of the state's cache misses.
void BM_Process_Bandai22_1000Subjects(benchmark::State& state) {
  const Case& k = bandai_case();
  const bool prefetch = state.range(0) != 0;
  constexpr int kSubjects = 1000;
  std::vector<SubjectState> subjects;
  subjects.reserve(kSubjects);
  for (int n = 0; n < kSubjects; ++n) {
    subjects.push_back(make_subject_state(k.model));
    set_style(k.model, subjects.back(), "elderly", 1.0f, 0.0f);
  }
  std::vector<float> out(static_cast<std::size_t>(k.channels));
  std::int64_t t = 1'700'000'000'000'000;
  int i = 0, who = 0, restyled = 0;
  const auto step = [&] {
    // Every subject at its own point of the clip.
    const int f = (i + 37 * who) % k.count;
    const float* in = k.frames.data() + static_cast<std::size_t>(f) * k.channels;
    const int next = who + 1 == kSubjects ? 0 : who + 1;
    if (prefetch) prefetch_state(k.model, subjects[static_cast<std::size_t>(next)]);
    const FrameResult r =
        process(k.model, subjects[static_cast<std::size_t>(who)], t, in, out.data());
    restyled += r.status == FrameStatus::kRestyled ? 1 : 0;
    who = next;
    if (who == 0) {
      t += k.frame_us;
      if (++i == k.count) i = 0;
    }
  };
  for (int w = 0; w < 2 * k.count * kSubjects; ++w) step();  // all of them warm
  time_frames(state, step, restyled, out);
}

void BM_Process_Bandai22(benchmark::State& state) { run_process(state, bandai_case()); }
void BM_Process_Cmu31(benchmark::State& state) { run_process(state, cmu_case()); }

// A Frame as a source sends it (132 channels, Bandai) and the daemon's
// output with its added fields.
v1::Frame input_frame() {
  const Case& k = bandai_case();
  v1::Frame f;
  f.set_version(io::kStreamProtocolVersion);
  f.set_subject("performer-0001");
  f.set_skeleton_id(k.library.skeleton.layout_id());
  f.set_frame_number(123456);
  f.set_capture_time_us(1'700'000'000'000'000);
  f.set_timecode("10:02:13:07");
  f.set_timecode_rate(30);
  for (int c = 0; c < k.channels; ++c) f.add_channels(k.frames[static_cast<std::size_t>(c)]);
  return f;
}

void BM_FrameDecode(benchmark::State& state) {
  std::string bytes;
  io::serialize_into(input_frame(), bytes);
  v1::Frame in;
  in.ParseFromString(bytes);  // warm: the repeated field has its capacity
  for (auto _ : state) {
    const bool ok = in.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()));
    benchmark::DoNotOptimize(ok);
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes.size()));
  state.counters["message_bytes"] = static_cast<double>(bytes.size());
}

void fill_daemon_fields(v1::Frame& out) {
  out.set_status(v1::FRAME_STATUS_RESTYLED);
  out.set_pass_reason(v1::PASS_REASON_NONE);
  out.set_style("elderly");
  out.set_weight(0.93f);
  out.set_action("walk");
  out.set_phase(0.42f);
  out.set_processing_latency_us(3);
}

void BM_FrameEncode(benchmark::State& state) {
  v1::Frame out = input_frame();
  fill_daemon_fields(out);
  std::string buffer;
  io::serialize_into(out, buffer);
  for (auto _ : state) {
    out.set_frame_number(out.frame_number() + 1);
    const bool ok = io::serialize_into(out, buffer);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(buffer.data());
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(buffer.size()));
  state.counters["message_bytes"] = static_cast<double>(buffer.size());
}

// The same frame through restyle::io::scan_frame (io/frame_wire.hpp): the
// fields found in place, channels copied out as the daemon would.
void BM_FrameScan(benchmark::State& state) {
  std::string bytes;
  io::serialize_into(input_frame(), bytes);
  std::vector<float> channels(static_cast<std::size_t>(bandai_case().channels));
  io::FrameView view;
  const std::uint64_t a0 = allocations();
  for (auto _ : state) {
    const bool ok = io::scan_frame(bytes, view);
    std::memcpy(channels.data(), view.channels, 4 * static_cast<std::size_t>(view.channel_count));
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(channels.data());
  }
  const std::uint64_t allocs = allocations() - a0;
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes.size()));
  state.counters["message_bytes"] = static_cast<double>(bytes.size());
  state.counters["allocs_per_frame"] =
      static_cast<double>(allocs) / static_cast<double>(state.iterations());
}

// BM_FrameEncode's output frame through restyle::io::encode_frame, into a
// buffer reused the way io::serialize_into reuses its string.
void BM_FrameEncodeWire(benchmark::State& state) {
  const v1::Frame m = [] {
    v1::Frame f = input_frame();
    fill_daemon_fields(f);
    return f;
  }();
  io::FrameOut out;
  out.version = m.version();
  out.subject = m.subject();
  out.skeleton_id = m.skeleton_id();
  out.frame_number = m.frame_number();
  out.capture_time_us = m.capture_time_us();
  out.timecode = m.timecode();
  out.channels = m.channels().data();
  out.channel_count = m.channels_size();
  out.timecode_rate = m.timecode_rate();
  out.style = m.style();
  out.weight = m.weight();
  out.action = m.action();
  out.phase = m.phase();
  out.processing_latency_us = m.processing_latency_us();
  out.status = m.status();
  out.pass_reason = m.pass_reason();
  std::string buffer(io::encoded_frame_size(out), '\0');
  buffer.reserve(2 * buffer.size());  // frame_number's varint grows as it counts
  const std::uint64_t a0 = allocations();
  for (auto _ : state) {
    ++out.frame_number;
    buffer.resize(io::encoded_frame_size(out));
    io::encode_frame(out, reinterpret_cast<unsigned char*>(buffer.data()));
    benchmark::DoNotOptimize(buffer.data());
  }
  const std::uint64_t allocs = allocations() - a0;
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(buffer.size()));
  state.counters["message_bytes"] = static_cast<double>(buffer.size());
  state.counters["allocs_per_frame"] =
      static_cast<double>(allocs) / static_cast<double>(state.iterations());
}

// What the daemon does with every frame apart from the filter: decode,
// copy to the output message, set its fields, encode.
void BM_FrameDecodeCopyEncode(benchmark::State& state) {
  std::string bytes, buffer;
  io::serialize_into(input_frame(), bytes);
  v1::Frame in, out;
  in.ParseFromString(bytes);
  out.CopyFrom(in);
  fill_daemon_fields(out);
  io::serialize_into(out, buffer);
  const std::uint64_t a0 = allocations();
  for (auto _ : state) {
    in.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()));
    out.CopyFrom(in);
    fill_daemon_fields(out);
    io::serialize_into(out, buffer);
    benchmark::DoNotOptimize(buffer.data());
  }
  state.counters["allocs_per_frame"] =
      static_cast<double>(allocations() - a0) / static_cast<double>(state.iterations());
}

// Training one style pair (normal -> elderly walk) from two 10-second clips:
// the base model from one base clip, Γ from it and one target clip.
void BM_TrainStylePair(benchmark::State& state) {
  SynthOptions o;
  o.duration_s = 10;
  o.noise_deg = 0.3;
  const Motion base = synthesize_gait(o);
  o.style = style_preset("elderly");
  o.start_phase = 0.3;
  o.seed = 2;
  const Motion target = synthesize_gait(o);
  const TrainOptions opts;
  for (auto _ : state) {
    ActionModel a = build_action_model("walk", "normal", {&base}, opts);
    a.offsets.push_back(train_offset(a, {&base}, {&target}, "elderly", opts));
    benchmark::DoNotOptimize(a.offsets.back().gamma.data());
  }
}

// BVH text parsing (the hierarchy and MOTION block of one take), MB/s.
void run_bvh(benchmark::State& state, const std::string& text) {
  for (auto _ : state) {
    Motion m = io::parse_bvh(text, "bench.bvh");
    benchmark::DoNotOptimize(m.values.data());
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(text.size()));
  state.counters["file_bytes"] = static_cast<double>(text.size());
}

void BM_BvhParse_Synth60s(benchmark::State& state) {
  static const std::string text = io::format_bvh(bandai_walk(60));
  run_bvh(state, text);
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

}  // namespace
}  // namespace restyle::bench

using namespace restyle::bench;

BENCHMARK(BM_Process_Bandai22);
BENCHMARK(BM_Process_Bandai22_1000Subjects)->Arg(0)->Arg(1);
BENCHMARK(BM_Process_Cmu31);
BENCHMARK(BM_FrameDecode);
BENCHMARK(BM_FrameEncode);
BENCHMARK(BM_FrameDecodeCopyEncode);
BENCHMARK(BM_FrameScan);
BENCHMARK(BM_FrameEncodeWire);
BENCHMARK(BM_TrainStylePair)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BvhParse_Synth60s)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  // A real take too, when ../shared/data is there (or RESTYLE_BENCH_BVH names a file).
  const char* env = std::getenv("RESTYLE_BENCH_BVH");
  const std::string real =
      env ? env : std::string(RESTYLE_SHARED_DIR) + "/data/bandai-2/dataset-2_walk_normal_001.bvh";
  static const std::string text = read_text(real);
  if (!text.empty())
    benchmark::RegisterBenchmark("BM_BvhParse_File", [](benchmark::State& s) {
      run_bvh(s, text);
    })->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
