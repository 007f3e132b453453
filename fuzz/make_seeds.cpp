// SPDX-License-Identifier: MIT
// Writes the seed corpora of every fuzz target into OUT/<target>/, from the
// BVH files given (the real takes, at fuzz time; nothing of them is
// committed) and from the synthetic walker:
//   restyle_fuzz_seeds OUT [BVH...]
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/io/stream.hpp"

namespace fs = std::filesystem;
using namespace restyle;

namespace {

int g_written = 0;

void put(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
  ++g_written;
}

// The text of a BVH file cut to its hierarchy and first `keep` frames, its
// own bytes (line ends, tabs, number forms) kept.
std::string truncated_bvh(const std::string& text, int keep) {
  const std::size_t motion = text.find("MOTION");
  if (motion == std::string::npos) return text.substr(0, 4096);
  std::size_t at = text.find('\n', motion);
  if (at == std::string::npos) return text;
  std::string out = text.substr(0, at + 1);
  std::size_t frames_end = text.find('\n', at + 1);
  std::size_t time_end =
      frames_end == std::string::npos ? frames_end : text.find('\n', frames_end + 1);
  if (time_end == std::string::npos) return text;
  out += "Frames: " + std::to_string(keep) + (text[frames_end - 1] == '\r' ? "\r\n" : "\n");
  out += text.substr(frames_end + 1, time_end - frames_end);
  std::size_t row = time_end + 1;
  for (int i = 0; i < keep && row < text.size(); ++i) {
    const std::size_t end = text.find('\n', row);
    out += text.substr(row, end == std::string::npos ? std::string::npos : end - row + 1);
    if (end == std::string::npos) break;
    row = end + 1;
  }
  return out;
}

std::string skeleton_payload(const std::string& subject, const Skeleton& s) {
  v1::SkeletonUpdate u;
  u.set_version(io::kStreamProtocolVersion);
  u.set_subject(subject);
  io::skeleton_to_proto(s, u.mutable_skeleton());
  u.set_nominal_frame_rate_hz(30);
  return u.SerializeAsString();
}

v1::Frame frame_of(const Motion& m, int row, std::uint64_t number, std::int64_t t_us) {
  v1::Frame f;
  f.set_version(io::kStreamProtocolVersion);
  f.set_skeleton_id(m.skeleton.layout_id());
  f.set_frame_number(number);
  f.set_capture_time_us(t_us);
  for (Eigen::Index c = 0; c < m.values.cols(); ++c)
    f.add_channels(static_cast<float>(m.values(row, c)));
  return f;
}

// Two subjects walking (alice from `a`, bob from `b`), interleaved, with
// every bad kind sprinkled in when `hostile`.
std::string stream_seed(const Motion& a, const Motion& b, int frames, bool hostile) {
  std::string out;
  out += fuzz::record(fuzz::kSkeleton, 0, skeleton_payload("alice", a.skeleton));
  out += fuzz::record(fuzz::kSkeleton, 1, skeleton_payload("bob", b.skeleton));
  const auto dt = static_cast<std::int64_t>(std::llround(a.frame_time_s * 1e6));
  for (int i = 0; i < frames; ++i) {
    const std::int64_t t = 1700000000000000 + i * dt;
    out += fuzz::record(
        fuzz::kFrame, 0,
        frame_of(a, i % static_cast<int>(a.values.rows()), 100 + i, t).SerializeAsString());
    out += fuzz::record(
        fuzz::kFrame, 1,
        frame_of(b, i % static_cast<int>(b.values.rows()), 7 + i, t).SerializeAsString());
    if (!hostile || i % 10 != 5) continue;
    v1::Frame bad = frame_of(a, 0, 100 + i, t + 1);
    bad.set_channels(3, std::numeric_limits<float>::quiet_NaN());
    out += fuzz::record(fuzz::kFrame, 0, bad.SerializeAsString());  // repeated number, NaN
    bad = frame_of(a, 0, 99 + i, t - dt);
    out += fuzz::record(fuzz::kFrame, 0, bad.SerializeAsString());  // backwards
    bad.clear_channels();
    bad.add_channels(1.0f);
    out += fuzz::record(fuzz::kFrame, 2, bad.SerializeAsString());  // unknown skeleton
    out += fuzz::record(fuzz::kFrame, 0, std::string("\xff\xff\xff", 3));
    out += fuzz::record(fuzz::kFrame, static_cast<std::uint8_t>(3 + i), "");  // a flood
    out += fuzz::record(fuzz::kRawTopic, 0, std::string("\x06pose/x", 7) + "payload");
  }
  v1::EndOfStream e;
  e.set_version(io::kStreamProtocolVersion);
  e.set_last_frame_number(100 + static_cast<std::uint64_t>(frames));
  out += fuzz::record(fuzz::kEos, 0, e.SerializeAsString());
  return out;
}

std::string control(const v1::ControlRequest& r) {
  return fuzz::record(0, 0, r.SerializeAsString());
}

void control_seeds(const fs::path& dir, const Motion& m) {
  const auto frame = [&](int i) {
    v1::Frame f = frame_of(m, i % static_cast<int>(m.values.rows()), 1 + i, 1000000 + i * 33333);
    return fuzz::record(1, 0, f.SerializeAsString());
  };
  std::vector<v1::ControlRequest> reqs(9);
  for (auto& r : reqs) r.set_version(io::kStreamProtocolVersion);
  reqs[0].mutable_set_style()->set_subject("alice");
  reqs[0].mutable_set_style()->set_style("exhausted");
  reqs[0].mutable_set_style()->set_weight(0.5f);
  reqs[0].mutable_set_style()->set_ramp_s(0.3f);
  reqs[1].mutable_set_style()->set_all_subjects(true);
  reqs[1].mutable_set_style()->set_style("elderly");
  reqs[2].mutable_set_bypass()->set_subject("alice");
  reqs[2].mutable_set_bypass()->set_on(true);
  reqs[2].mutable_set_bypass()->set_ramp_s(0.2f);
  reqs[3].mutable_list();
  reqs[4].mutable_stats();
  reqs[5].mutable_reload();
  reqs[6].set_version(2);
  reqs[6].mutable_stats();
  reqs[7].mutable_set_style()->set_subject("zed");
  reqs[7].mutable_set_style()->set_style("sprightly");
  // reqs[8]: no request set
  std::string all;
  for (std::size_t i = 0; i < reqs.size(); ++i) {
    put(dir, "request-" + std::to_string(i), control(reqs[i]));
    all += frame(static_cast<int>(i)) + control(reqs[i]);
  }
  for (int i = 0; i < 40; ++i) all += frame(10 + i);
  all += control(reqs[4]);
  put(dir, "mixed", all);
}

// A three-joint library, K = 2 and N = 4: a small seed for the loader.
StyleLibrary tiny_library() {
  StyleLibrary lib;
  const auto joint = [](const char* name, int parent, std::vector<Channel> ch, int first) {
    Joint j;
    j.name = name;
    j.parent = parent;
    j.offset = {0, parent < 0 ? 90.0 : 10.0, 0};
    j.channels = std::move(ch);
    j.first_channel = first;
    return j;
  };
  lib.skeleton.joints = {
      joint("Hips", -1,
            {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kZrotation,
             Channel::kXrotation, Channel::kYrotation},
            0),
      joint("Spine", 0, {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation}, 6),
      joint("Head", 1, {Channel::kXrotation, Channel::kYrotation, Channel::kZrotation}, 9)};
  lib.skeleton.joints[2].has_end_site = true;
  lib.skeleton.joints[2].end_site = {0, 5, 0};
  const int channels = lib.skeleton.channel_count();
  ActionModel a;
  a.name = "walk";
  a.base_style = "normal";
  a.steps_per_cycle = 2;
  a.samples_per_step = 4;
  const int rows = a.cycle_samples();
  a.reference_cycle = MotionMatrix::Zero(rows, channels);
  for (int r = 0; r < rows; ++r)
    for (int c = 3; c < channels; ++c) a.reference_cycle(r, c) = 20 * std::sin(0.7 * r + c);
  a.boundary_poses = a.reference_cycle.topRows(a.steps_per_cycle);
  a.channel_mean = Eigen::VectorXd::Zero(channels);
  a.channel_std = Eigen::VectorXd::Ones(channels);
  a.phi_channels.assign(static_cast<std::size_t>(channels), 0);
  for (int c = 3; c < channels; ++c) a.phi_channels[static_cast<std::size_t>(c)] = 1;
  a.step_period_s = 0.5;
  a.step_mean_s = 0.5;
  a.step_std_s = 0.05;
  StyleOffset o;
  o.from_style = "normal";
  o.to_style = "elderly";
  o.mask.assign(static_cast<std::size_t>(channels), 0);
  o.gamma = MotionMatrix::Zero(rows, channels);
  for (int c = 6; c < channels; ++c) {
    o.mask[static_cast<std::size_t>(c)] = 1;
    for (int r = 0; r < rows; ++r) o.gamma(r, c) = 5 * std::cos(0.3 * r);
  }
  o.cutoff_harmonics = 4;
  o.base_cycles = 3;
  o.target_cycles = 3;
  o.target_step_s = 0.6;
  a.offsets.push_back(o);
  lib.actions.push_back(a);
  return lib;
}

io::Recording recording_of(const Motion& m, int frames) {
  io::Recording rec;
  rec.subject = "alice";
  rec.closed_us = 1700000001000000;
  rec.messages.push_back(
      {io::RecordKind::kSkeleton, 1700000000000000, skeleton_payload("alice", m.skeleton)});
  for (int i = 0; i < frames; ++i) {
    v1::Frame f =
        frame_of(m, i % static_cast<int>(m.values.rows()), 1 + i, 1700000000000000 + i * 33333);
    f.set_subject("alice");
    rec.messages.push_back(
        {io::RecordKind::kFrame, 1700000000000000 + i * 33333 + 900, f.SerializeAsString()});
  }
  v1::EndOfStream e;
  e.set_subject("alice");
  e.set_last_frame_number(static_cast<std::uint64_t>(frames));
  rec.messages.push_back({io::RecordKind::kEndOfStream, 1700000001000000, e.SerializeAsString()});
  return rec;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: restyle_fuzz_seeds OUT [BVH...]\n");
    return 2;
  }
  const fs::path out = argv[1];
  std::vector<Motion> clips;
  for (int i = 2; i < argc; ++i) {
    const std::string path = argv[i];
    const std::string name = fs::path(path).stem().string();
    try {
      const std::string text = io::read_file(path);
      put(out / "bvh", name + ".bvh", truncated_bvh(text, 3));
      Motion m = io::read_bvh(path);
      m.values = m.values.topRows(std::min<Eigen::Index>(m.values.rows(), 120)).eval();
      clips.push_back(std::move(m));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "restyle_fuzz_seeds: skipped %s: %s\n", path.c_str(), e.what());
    }
  }
  SynthOptions o;
  o.duration_s = 4;
  const Motion walk = synthesize_gait(o);
  o.style = style_preset("elderly");
  o.action = "run";
  const Motion run = synthesize_gait(o);
  Motion tiny = walk;
  tiny.values = walk.values.topRows(3).eval();
  put(out / "bvh", "synth-walk.bvh", io::format_bvh(tiny));

  const StyleLibrary& lib = fuzz::synth_library();
  const std::string file = io::encode_library(lib, "synth.rslib");
  put(out / "library", "synth-file", std::string("\x01", 1) + file);
  put(out / "library", "synth-payload",
      std::string("\x00", 1) + file.substr(io::kLibraryHeaderBytes));
  const std::string tiny_file = io::encode_library(tiny_library(), "tiny.rslib");
  put(out / "library", "tiny-file", std::string("\x01", 1) + tiny_file);
  put(out / "library", "tiny-payload",
      std::string("\x00", 1) + tiny_file.substr(io::kLibraryHeaderBytes));

  put(out / "stream", "synth-clean", stream_seed(walk, run, 60, false));
  put(out / "stream", "synth-hostile", stream_seed(walk, run, 60, true));
  for (std::size_t i = 0; i + 1 < clips.size() && i < 6; i += 2)
    put(out / "stream", "real-" + std::to_string(i),
        stream_seed(clips[i], clips[i + 1], 90, i % 4 == 2));

  // fuzz_frame_wire: single Frame payloads, plain and with every field set.
  for (int i = 0; i < 3; ++i) {
    v1::Frame f = frame_of(i == 2 ? run : walk, 10 * i, 100 + i, 1700000000000000 + i * 33333);
    if (i > 0) {
      f.set_subject("alice");
      f.set_timecode("10:02:13;07.1");
      f.set_timecode_rate(30);
    }
    if (i == 2) {
      f.set_style("elderly");
      f.set_weight(0.5f);
      f.set_action("walk");
      f.set_phase(0.25f);
      f.set_processing_latency_us(12);
      f.set_status(v1::FRAME_STATUS_RESTYLED);
      f.set_pass_reason(v1::PASS_REASON_NONE);
    }
    put(out / "frame_wire", "frame-" + std::to_string(i), f.SerializeAsString());
  }

  control_seeds(out / "control", walk);

  put(out / "recording", "synth", io::encode_recording(recording_of(walk, 30), "synth.rsrec"));
  // Format 1 has no checksums: mutations there reach the payload checks too.
  put(out / "recording", "synth-v1",
      io::encode_recording(recording_of(walk, 30), "synth.rsrec", 1));
  for (std::size_t i = 0; i < clips.size() && i < 3; ++i)
    put(out / "recording", "real-" + std::to_string(i),
        io::encode_recording(recording_of(clips[i], 20), "real.rsrec"));
  std::printf("restyle_fuzz_seeds: %d seeds in %s\n", g_written, out.c_str());
  return 0;
}
