// SPDX-License-Identifier: MIT
// The restyle-replay command line on bad input: one clear line on stderr, a
// non-zero exit, and nothing half-written left behind.
#include <gtest/gtest.h>
#include <pthread.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>
#include <zmq.hpp>

#include "restyle/core/synth.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/curve_keys.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/cli.hpp"
#include "restyle/replay/player.hpp"
#include "restyle/replay/repair.hpp"
#include "support/test_support.hpp"

namespace restyle::replay {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int code;
  std::string err, out;
};

CliRun cli(std::vector<std::string> args) {
  args.insert(args.begin(), "restyle-replay");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  const int code = run_replay_cli(static_cast<int>(argv.size()), argv.data());
  CliRun r{code, testing::internal::GetCapturedStderr(), testing::internal::GetCapturedStdout()};
  return r;
}

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

bool has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::vector<std::string> files_in(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

class ReplayCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::temp_dir("replay-cli");
    SynthOptions o;
    o.duration_s = 1;
    io::write_bvh(path("ok.bvh"), synthesize_gait(o));
  }
  std::string path(const std::string& name) const { return dir_ + "/" + name; }
  // `play FILE` that must fail with exit `code` and one line naming `file` and saying `what`.
  void expect_play_fails(const std::string& file, const std::string& what, int code = 1) {
    const CliRun r = cli({"play", file, "--pub", "tcp://127.0.0.1:*", "--no-wait"});
    EXPECT_EQ(r.code, code) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_TRUE(has(r.err, "restyle-replay: " + file)) << r.err;
    EXPECT_TRUE(has(r.err, what)) << r.err;
    EXPECT_EQ(r.out, "");
  }
  // Runs `args`, which must fail with exit `code` and one line saying `what`;
  // the run.
  CliRun expect_fails(const std::vector<std::string>& args, int code, const std::string& what) {
    const CliRun run = cli(args);
    EXPECT_EQ(run.code, code) << run.err;
    EXPECT_EQ(lines(run.err), 1) << run.err;
    EXPECT_TRUE(has(run.err, what)) << run.err;
    return run;
  }
  // Writes `bytes` to IN and runs `repair IN -o OUT`, which must succeed
  // quietly; its report.
  std::string repaired(const std::string& bytes, const std::string& in, const std::string& out) {
    std::ofstream(path(in), std::ios::binary) << bytes;
    const CliRun run = cli({"repair", path(in), "-o", path(out)});
    EXPECT_EQ(run.code, 0) << run.err;
    EXPECT_EQ(run.err, "");
    return run.out;
  }
  std::string dir_;
};

TEST_F(ReplayCli, PlayMissingFile) { expect_play_fails(path("nope.bvh"), "cannot open"); }

TEST_F(ReplayCli, PlayUnreadableFile) {
  fs::create_directory(path("folder.bvh"));
  expect_play_fails(path("folder.bvh"), "is a directory");
  if (geteuid() != 0) {  // root reads whatever the mode says
    std::ofstream(path("locked.bvh")) << "HIERARCHY\n";
    chmod(path("locked.bvh").c_str(), 0);
    expect_play_fails(path("locked.bvh"), "cannot open");
  }
}

TEST_F(ReplayCli, PlayBvhThatDoesNotParse) {
  std::ofstream(path("bad.bvh")) << "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0\n";
  expect_play_fails(path("bad.bvh"), path("bad.bvh") + ":4:");
  std::ofstream(path("empty.bvh")).flush();
  expect_play_fails(path("empty.bvh"), "empty");
}

// Subject "jo": a skeleton, then `frames` frames numbered from 0 at 20 Hz.
io::Recording jo_recording(int frames) {
  io::Recording r;
  r.subject = "jo";
  v1::SkeletonUpdate u;
  u.set_subject("jo");
  io::skeleton_to_proto(bandai_like_skeleton(), u.mutable_skeleton());
  r.messages.push_back({io::RecordKind::kSkeleton, 0, u.SerializeAsString()});
  for (int i = 0; i < frames; ++i) {
    v1::Frame f;
    f.set_frame_number(static_cast<std::uint64_t>(i));
    f.set_capture_time_us(i * 50000);
    for (int c = 0; c < bandai_like_skeleton().channel_count(); ++c) f.add_channels(1.0f * c);
    r.messages.push_back({io::RecordKind::kFrame, 0, f.SerializeAsString()});
  }
  return r;
}

// Where record `i` (0 = the skeleton) of an encoded jo_recording starts.
std::size_t record_at(const io::Recording& r, std::size_t i) {
  std::size_t at = 18 + r.subject.size();
  for (std::size_t k = 0; k < i; ++k) at += io::kRecordHeaderBytes + r.messages[k].payload.size();
  return at;
}

TEST_F(ReplayCli, PlayRecordingCutOffMidFrame) {
  const io::Recording r = jo_recording(4);
  const std::string bytes = io::encode_recording(r, "x");
  std::ofstream(path("cut.rsrec"), std::ios::binary) << bytes.substr(0, bytes.size() - 100);
  expect_play_fails(path("cut.rsrec"), "truncated inside frame 4 (counting from 1)");
  expect_play_fails(path("cut.rsrec"), "byte offset");
  std::ofstream(path("whole.rsrec"), std::ios::binary) << bytes;
  const CliRun ok = cli(
      {"play", path("whole.rsrec"), "--pub", "tcp://127.0.0.1:*", "--no-wait", "--speed", "max"});
  EXPECT_EQ(ok.code, 0) << ok.err;
  EXPECT_TRUE(has(ok.out, "played jo (4 frames")) << ok.out;
  EXPECT_EQ(lines(ok.out), 1);
}

// A recording with a flipped bit in frame 4 and cut inside frame 9: play
// refuses it and says how many frames repair keeps; repair writes them into a
// file that plays, and reports every damaged place.
TEST_F(ReplayCli, RepairKeepsTheGoodFramesOfADamagedRecording) {
  const io::Recording r = jo_recording(10);
  std::string bytes = io::encode_recording(r, "x");
  bytes[record_at(r, 4) + io::kRecordHeaderBytes + 20] ^= 0x08;
  bytes.resize(record_at(r, 9) + 30);
  std::ofstream(path("bad.rsrec"), std::ios::binary) << bytes;
  expect_play_fails(path("bad.rsrec"), "frame 4 (counting from 1) at byte offset " +
                                           std::to_string(record_at(r, 4)) + ": checksum mismatch");
  expect_play_fails(path("bad.rsrec"), "`restyle-replay repair " + path("bad.rsrec") +
                                           " -o NEW.rsrec` keeps its 7 good frames");

  const std::string fix = repaired(bytes, "bad.rsrec", "fixed.rsrec");
  EXPECT_TRUE(has(fix,
                  "7 frames (0..7) and 1 other records written; 1 gap, 1 frame numbers "
                  "missing; 2 damaged places; the end record was missing"))
      << fix;
  EXPECT_TRUE(has(fix, "  bytes " + std::to_string(record_at(r, 4)) + ".." +
                           std::to_string(record_at(r, 5)) + ": frame 4 (counting from 1)"))
      << fix;
  EXPECT_TRUE(has(fix, "  bytes " + std::to_string(record_at(r, 9)) + ".." +
                           std::to_string(bytes.size()) +
                           ": truncated inside frame 8 (counting the frames kept)"))
      << fix;
  EXPECT_EQ(lines(fix), 3) << fix;
  const io::Recording fixed = io::read_recording(path("fixed.rsrec"));
  std::vector<std::string> kept;
  for (std::size_t i : {0, 1, 2, 3, 5, 6, 7, 8}) kept.push_back(r.messages[i].payload);
  std::vector<std::string> got;
  for (const io::RecordedMessage& m : fixed.messages) got.push_back(m.payload);
  EXPECT_EQ(got, kept);
  const CliRun play = cli(
      {"play", path("fixed.rsrec"), "--pub", "tcp://127.0.0.1:*", "--no-wait", "--speed", "max"});
  EXPECT_EQ(play.code, 0) << play.err;
  EXPECT_TRUE(has(play.out, "played jo (7 frames")) << play.out;

  // A whole file is copied, and says so.
  const std::string whole =
      repaired(io::encode_recording(r, "x", 1), "whole.rsrec", "whole2.rsrec");
  EXPECT_TRUE(has(whole,
                  "10 frames (0..9) and 1 other records written; the file was whole "
                  "(format 1, now written as format 2)"))
      << whole;
  EXPECT_EQ(io::read_recording(path("whole2.rsrec")).frame_count(), 10u);
}

// The bytes of VmData in /proc/self/status: the private writable memory
// (heap and anonymous mappings) that RLIMIT_DATA limits.
std::size_t data_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmData:", 0) == 0) return std::stoull(line.substr(7)) * 1024;
  return 0;
}

constexpr std::uint64_t kLongTake = 80000;  // frames: 44 MB of 132 channels

// Runs `run(limit)` in a child process, which must exit 0. AddressSanitizer's
// allocator cannot map its memory under RLIMIT_DATA at all: there the work
// runs here, without the limit, for the sanitizer's checks alone.
void within_limit(const std::function<int(std::size_t)>& run, std::size_t limit) {
#if defined(__SANITIZE_ADDRESS__)
  EXPECT_EQ(run(0), 0) << "(under AddressSanitizer: no memory limit)";
#else
  EXPECT_EXIT(std::_Exit(run(limit)), ::testing::ExitedWithCode(0), "");
#endif
}

// Repairs `input` into `output` with the data segment limited to `limit`
// bytes (0: no limit); 0 when every frame was kept.
int repair_within(const std::string& input, const std::string& output, std::size_t limit) {
  const rlimit data{limit, RLIM_INFINITY};
  if (limit > 0 && ::setrlimit(RLIMIT_DATA, &data) != 0) return 3;
  try {
    return repair_recording(input, output).frames == kLongTake ? 0 : 4;
  } catch (const std::bad_alloc&) {
    return 5;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 6;
  }
}

// Plays the recording `file` flat out, with the data segment limited to
// `limit` bytes (0: no limit); 0 when every frame was sent.
int play_within(const std::string& file, std::size_t limit) {
  // libzmq's threads with stacks of 1 MB: the default follows `ulimit -s`,
  // and their stacks count as data.
  pthread_attr_t small;
  if (::pthread_attr_init(&small) != 0 || ::pthread_attr_setstacksize(&small, 1 << 20) != 0 ||
      ::pthread_setattr_default_np(&small) != 0)
    return 7;
  const rlimit data{limit, RLIM_INFINITY};
  if (limit > 0 && ::setrlimit(RLIMIT_DATA, &data) != 0) return 3;
  try {
    PlayOptions o;
    o.files = {file};
    o.pub_endpoint = "tcp://127.0.0.1:*";
    o.speed = 0;
    o.wait_subscribers = 0;
    Player player(o);
    const volatile std::sig_atomic_t never = 0;
    return player.run(never).frames_sent == kLongTake ? 0 : 4;
  } catch (const std::bad_alloc&) {
    return 5;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 6;
  }
}

// A take of hours is repaired in the memory of a few records: the input is
// mapped, and each record kept goes out as it is found. It is played from
// its mapped file too. A child process
// whose data may grow by a third of the file's size (the heap and private
// memory, not the file's read-only mapping) repairs a 44 MB cut-off
// recording into a recording and into a BVH; reading the file onto the heap
// alone would pass that limit.
TEST_F(ReplayCli, ATakeLargerThanItsMemoryIsRepairedAndPlayedFromItsFile) {
  const Skeleton skeleton = bandai_like_skeleton();
  {
    io::RecordingWriter w(path("long.rsrec"), "jo");
    v1::SkeletonUpdate u;
    u.set_subject("jo");
    io::skeleton_to_proto(skeleton, u.mutable_skeleton());
    w.append(io::RecordKind::kSkeleton, 0, u.SerializeAsString());
    v1::Frame f;
    for (int c = 0; c < skeleton.channel_count(); ++c) f.add_channels(0.5f * c);
    for (int i = 0; i < static_cast<int>(kLongTake); ++i) {
      f.set_frame_number(static_cast<std::uint64_t>(i));
      f.set_capture_time_us(i * 8333);
      f.set_channels(0, static_cast<float>(i));
      w.append(io::RecordKind::kFrame, i, f.SerializeAsString());
      if (i % 4096 == 0) w.flush();
    }
    w.flush();
  }  // unfinished: the partial file, cut off at its last record
  std::string partial;
  for (const auto& e : fs::directory_iterator(dir_))
    if (e.path().filename().string().rfind("long.rsrec.partial-", 0) == 0)
      partial = e.path().string();
  ASSERT_FALSE(partial.empty());
  const std::size_t size = fs::file_size(partial);
  ASSERT_GT(size, 40u << 20);
  for (const char* out : {"long.rsrec", "long.bvh"})
    within_limit([&](std::size_t limit) { return repair_within(partial, path(out), limit); },
                 data_bytes() + size / 3);
  const io::Recording r = io::read_recording(path("long.rsrec"));
  ASSERT_EQ(r.frame_count(), kLongTake);
  v1::Frame last;
  ASSERT_TRUE(last.ParseFromString(r.messages.back().payload));
  EXPECT_EQ(last.frame_number(), kLongTake - 1);
  EXPECT_EQ(last.channels(0), static_cast<float>(kLongTake - 1));
  const Motion m = io::read_bvh(path("long.bvh"));
  ASSERT_EQ(m.frame_count(), static_cast<int>(kLongTake));
  EXPECT_EQ(m.values(static_cast<int>(kLongTake) - 1, 0), static_cast<double>(kLongTake - 1));
  EXPECT_EQ(m.frame_time_s, 8333e-6);
  // Played, it is mapped and its records are views into it: the recording
  // read onto the heap and decoded took twice its size. libzmq's two
  // threads' stacks (1 MB each here) count as data too.
  within_limit([&](std::size_t limit) { return play_within(path("long.rsrec"), limit); },
               data_bytes() + (4u << 20) + size / 3);
}

// Writes a finished recording of `frames` frames of `subject` to `file`; the
// frames' payloads.
std::vector<std::string> write_take(const std::string& file, const std::string& subject,
                                    int frames) {
  io::RecordingWriter w(file, subject);
  v1::SkeletonUpdate u;
  u.set_subject(subject);
  io::skeleton_to_proto(bandai_like_skeleton(), u.mutable_skeleton());
  w.append(io::RecordKind::kSkeleton, 0, u.SerializeAsString());
  v1::Frame f;
  f.set_subject(subject);
  for (int c = 0; c < bandai_like_skeleton().channel_count(); ++c) f.add_channels(0.25f * c);
  std::vector<std::string> payloads;
  constexpr std::int64_t kStepUs = 50000;
  for (int i = 0; i < frames; ++i) {
    f.set_frame_number(static_cast<std::uint64_t>(i));
    f.set_capture_time_us(i * kStepUs);
    f.set_channels(0, static_cast<float>(i));
    payloads.push_back(f.SerializeAsString());
    w.append(io::RecordKind::kFrame, i * kStepUs, payloads.back());
  }
  v1::EndOfStream e;
  e.set_subject(subject);
  e.set_last_frame_number(static_cast<std::uint64_t>(frames - 1));
  w.append(io::RecordKind::kEndOfStream, frames * kStepUs, e.SerializeAsString());
  (void)w.finish(frames * kStepUs);
  return payloads;
}

// Waits up to 20 s for `ready`, polling.
bool wait_for(const std::function<bool()>& ready) {
  for (int i = 0; i < 20000; ++i) {
    if (ready()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

// A recording truncated while it plays (its mapped pages gone: a SIGBUS,
// which ended the player) ends its own subject, with its end of stream, and
// an error; nothing read from the part that went away is sent, and the other
// subject plays to its end.
TEST_F(ReplayCli, ARecordingTruncatedWhileItPlaysEndsItsSubjectAlone) {
  constexpr int kFrames = 20000;
  const std::vector<std::string> ann = write_take(path("ann.rsrec"), "ann", kFrames);
  const std::vector<std::string> bob = write_take(path("bob.rsrec"), "bob", 200);
  const std::size_t size = fs::file_size(path("ann.rsrec"));
  const std::size_t cut = size * 2 / 3;
  const std::string socket = path("play.sock");
  CliRun run{};
  std::thread player([&] {
    run = cli({"play", path("ann.rsrec"), path("bob.rsrec"), "--pub", "ipc://" + socket,
               "--wait-subscribers", "1", "--speed", "max", "--drain", "60"});
  });
  const bool bound = wait_for([&] { return fs::exists(socket); });
  std::map<std::string, std::vector<std::string>> got;
  bool cut_done = false;
  if (bound) {
    zmq::context_t context(1);
    zmq::socket_t sub(context, zmq::socket_type::sub);
    sub.set(zmq::sockopt::linger, 0);
    // A short queue: the player, held by it (it never drops), is a few
    // thousand frames ahead at most when the cut comes.
    sub.set(zmq::sockopt::rcvhwm, 100);
    sub.set(zmq::sockopt::subscribe, "");
    sub.connect("ipc://" + socket);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while ((got["eos/ann"].empty() || got["eos/bob"].empty()) &&
           std::chrono::steady_clock::now() < deadline) {
      zmq::pollitem_t item{sub.handle(), 0, ZMQ_POLLIN, 0};
      if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) <= 0) continue;
      zmq::message_t t, m;
      while (io::recv_envelope(sub, t, m) == 2) {
        got[t.to_string()].push_back(m.to_string());
        // Playing, 100 frames in: cut the file to two thirds.
        if (!cut_done && got["frame/ann"].size() == 100) {
          fs::resize_file(path("ann.rsrec"), cut);
          cut_done = true;
        }
      }
    }
  }
  player.join();
  ASSERT_TRUE(bound) << "the player never bound " << socket;
  ASSERT_TRUE(cut_done);
  EXPECT_EQ(run.code, 1) << run.err;
  EXPECT_EQ(lines(run.err), 1) << run.err;
  EXPECT_TRUE(has(run.err, "restyle-replay: " + path("ann.rsrec") + ": changed while it was read"))
      << run.err;
  EXPECT_TRUE(has(run.out, "; ann ended after ")) << run.out;
  // ann: the frames before the cut, each the recorded bytes: all of them
  // but those in the two pages before it (not trusted) and its record.
  const std::vector<std::string>& a = got["frame/ann"];
  std::size_t shortest = ann.front().size(), longest = 0;
  for (const std::string& f : ann) {
    shortest = std::min(shortest, f.size());
    longest = std::max(longest, f.size());
  }
  const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  EXPECT_LT(a.size() * (shortest + io::kRecordHeaderBytes), cut);
  // (8 pages: the file's header and skeleton, the two pages not trusted.)
  EXPECT_GE(a.size(), (cut - 8 * page) / (longest + io::kRecordHeaderBytes));
  for (std::size_t i = 0; i < a.size() && i < ann.size(); ++i)
    ASSERT_EQ(a[i], ann[i]) << "frame " << i << " of ann is not what was recorded";
  ASSERT_EQ(got["eos/ann"].size(), 1u)
      << run.out << " bob frames " << got["frame/bob"].size() << " eos/bob "
      << got["eos/bob"].size() << " ann frames " << got["frame/ann"].size();
  v1::EndOfStream eos;
  ASSERT_TRUE(eos.ParseFromString(got["eos/ann"].front()));
  EXPECT_EQ(eos.last_frame_number(), a.size() - 1) << "the last frame sent, not the recorded end";
  EXPECT_TRUE(has(run.out, "ann ended after " + std::to_string(a.size()) + " frames")) << run.out;
  // bob: every frame.
  EXPECT_EQ(got["frame/bob"], bob);
  EXPECT_EQ(got["eos/bob"].size(), 1u);
}

// Plays `file` flat out on an ipc endpoint in `dir` with `extra` options,
// into a subscriber whose queue holds `queue` messages and that sleeps
// `pause` after each; what it received, by topic, the run, and how long the
// player took to end once the subscriber had left.
std::tuple<std::map<std::string, std::vector<std::string>>, CliRun, std::chrono::nanoseconds>
play_into_slow_subscriber(const std::string& dir, const std::string& file,
                          std::vector<std::string> extra, int queue,
                          std::chrono::microseconds pause) {
  const std::string socket = dir + "/slow.sock";
  std::error_code ec;
  fs::remove(socket, ec);
  CliRun run{};
  std::atomic<bool> finished{false};
  std::vector<std::string> args = {"play", file, "--pub", "ipc://" + socket, "--speed", "max"};
  args.insert(args.end(), extra.begin(), extra.end());
  std::thread player([&] {
    run = cli(args);
    finished = true;
  });
  std::map<std::string, std::vector<std::string>> got;
  if (wait_for([&] { return fs::exists(socket); })) {
    zmq::context_t context(1);
    zmq::socket_t sub(context, zmq::socket_type::sub);
    sub.set(zmq::sockopt::linger, 0);
    sub.set(zmq::sockopt::rcvhwm, queue);
    sub.set(zmq::sockopt::subscribe, "");
    sub.connect("ipc://" + socket);
    // Until the end of stream, or a second of nothing once the player is done.
    auto quiet_since = std::chrono::steady_clock::now();
    while (got.count("eos/jo") == 0) {
      zmq::message_t t, m;
      if (io::recv_envelope(sub, t, m) == 2) {
        got[t.to_string()].push_back(m.to_string());
        quiet_since = std::chrono::steady_clock::now();
        std::this_thread::sleep_for(pause);
        continue;
      }
      if (finished && std::chrono::steady_clock::now() - quiet_since > std::chrono::seconds(1))
        break;
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }
  const auto left = std::chrono::steady_clock::now();
  player.join();
  return {got, run, std::chrono::steady_clock::now() - left};
}

// A subscriber behind its queue when the player ends still gets every frame
// and the end of stream: the player keeps the stream open while it is
// connected (--drain, 1 s by default). libzmq drops what such a subscriber
// has not read from the connection when the publisher closes on it.
TEST_F(ReplayCli, APlayEndingOnASlowSubscriberLosesNothing) {
  const std::vector<std::string> frames = write_take(path("jo.rsrec"), "jo", 3000);
  // (A long drain: under the sanitizers a slow subscriber is slower still.
  // It ends when the subscriber leaves.)
  const auto [got, run, after_leaving] = play_into_slow_subscriber(
      dir_, path("jo.rsrec"), {"--drain", "60"}, 10, std::chrono::microseconds(50));
  EXPECT_EQ(run.code, 0) << run.err;
  EXPECT_LT(after_leaving, std::chrono::seconds(30)) << "the drain ends when no one is left";
  ASSERT_TRUE(got.count("frame/jo"));
  EXPECT_EQ(got.at("frame/jo").size(), frames.size());
  EXPECT_TRUE(got.at("frame/jo") == frames) << "the frames, in order, byte for byte";
  ASSERT_TRUE(got.count("eos/jo")) << "no end of stream";
  EXPECT_EQ(got.at("eos/jo").size(), 1u);
}

// A recording truncated while it is repaired is not half repaired: the
// repair stops with an error, leaves no output, and what is left can be
// repaired again.
TEST_F(ReplayCli, ARecordingTruncatedWhileItIsRepairedLeavesNothing) {
  constexpr int kFrames = 60000;  // 33 MB: the output shows progress long before the end
  const std::vector<std::string> frames = write_take(path("long.rsrec"), "jo", kFrames);
  const std::size_t size = fs::file_size(path("long.rsrec"));
  CliRun run{};
  std::atomic<bool> finished{false};
  std::thread repair([&] {
    run = cli({"repair", path("long.rsrec"), "-o", path("fixed.rsrec")});
    finished = true;
  });
  // Once the repair has written its first flush (a fourteenth of the way),
  // cut the input at 9/10.
  const bool started = wait_for([&] {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir_, ec))
      if (e.path().filename().string().rfind("fixed.rsrec.partial-", 0) == 0 &&
          fs::file_size(e.path(), ec) > 0)
        return true;
    return finished.load();
  });
  fs::resize_file(path("long.rsrec"), size * 9 / 10);
  repair.join();
  ASSERT_TRUE(started);
  if (run.code == 0 && has(run.out, std::to_string(kFrames) + " frames"))
    GTEST_SKIP() << "the repair ended before the cut (" << run.out << ")";
  EXPECT_EQ(run.code, 1) << run.out << run.err;
  EXPECT_EQ(lines(run.err), 1) << run.err;
  EXPECT_TRUE(has(run.err, "restyle-replay: " + path("long.rsrec") + ": changed while it was read"))
      << run.err;
  EXPECT_TRUE(has(run.err, "nothing was written")) << run.err;
  EXPECT_EQ(files_in(dir_).size(), 2u) << "ok.bvh and long.rsrec, nothing else";
  // What is left repairs: the frames before the cut.
  const CliRun again = cli({"repair", path("long.rsrec"), "-o", path("fixed.rsrec")});
  EXPECT_EQ(again.code, 0) << again.err;
  const io::Recording fixed = io::read_recording(path("fixed.rsrec"));
  EXPECT_GT(fixed.frame_count(), static_cast<std::size_t>(kFrames) / 2);
  EXPECT_LT(fixed.frame_count(), static_cast<std::size_t>(kFrames));
}

// What is not a file is refused by name before a byte is read: a device
// would be read until memory ran out (`repair /dev/zero` and `play
// /dev/zero` did). A pipe is read to its end, and played; repair, which
// maps its input, refuses one.
TEST_F(ReplayCli, DevicesArePlainlyRefusedAndPipesRead) {
  EXPECT_THROW(
      {
        try {
          io::read_file("/dev/zero");
        } catch (const io::FileError& e) {
          EXPECT_EQ(std::string(e.what()), "/dev/zero: is a character device, expected a file");
          throw;
        }
      },
      io::FileError);
  expect_fails({"repair", "/dev/zero", "-o", path("z.rsrec")}, 1, "is a character device");
  expect_play_fails("/dev/zero", "is a character device, expected a file");
  ASSERT_EQ(::mkfifo(path("pipe").c_str(), 0600), 0);
  std::thread writer([&] { std::ofstream(path("pipe"), std::ios::binary) << "through a pipe"; });
  EXPECT_EQ(io::read_file(path("pipe")), "through a pipe");
  writer.join();
  expect_fails({"repair", path("pipe"), "-o", path("p.rsrec")}, 1, "is not a regular file");
  // play reads a clip from a pipe (`play <(zcat take.bvh.gz)`), and maps a file.
  std::thread clip(
      [&] { std::ofstream(path("pipe"), std::ios::binary) << io::read_file(path("ok.bvh")); });
  PlayOptions o;
  o.files = {path("pipe")};
  o.rate_hz = 0;  // as the file says
  o.pub_endpoint = "tcp://127.0.0.1:*";
  o.speed = 0;
  o.wait_subscribers = 0;
  std::unique_ptr<Player> player;
  try {
    player = std::make_unique<Player>(o);
  } catch (const std::exception& e) {
    ADD_FAILURE() << e.what();
    std::ifstream release_the_writer(path("pipe"));
  }
  clip.join();
  ASSERT_TRUE(player);
  const volatile std::sig_atomic_t never = 0;
  const PlaySummary played = player->run(never);
  EXPECT_EQ(played.frames_sent,
            static_cast<std::uint64_t>(io::read_bvh(path("ok.bvh")).frame_count()));
  EXPECT_FALSE(fs::exists(path("z.rsrec")));
  EXPECT_FALSE(fs::exists(path("p.rsrec")));
}

// play waiting for subscribers says, after a second, which topics nobody
// covers yet and what is subscribed: a renderer that subscribed to one
// performer of two was a silent hang. Once the other is covered it plays.
// Subjects alice and bob (copies of ok.bvh), played flat out once one
// subscriber covers each.
PlayOptions alice_and_bob(const std::string& dir) {
  fs::copy_file(dir + "/ok.bvh", dir + "/alice.bvh");
  fs::copy_file(dir + "/ok.bvh", dir + "/bob.bvh");
  PlayOptions o;
  o.files = {dir + "/alice.bvh", dir + "/bob.bvh"};
  o.pub_endpoint = "tcp://127.0.0.1:*";
  o.speed = 0;
  o.wait_subscribers = 1;
  return o;
}

TEST_F(ReplayCli, WaitingForSubscribersNamesTheTopicsNotCovered) {
  Player player(alice_and_bob(dir_));
  std::mutex m;
  std::vector<std::string> said;
  player.set_status([&](const std::string& line) {
    std::lock_guard<std::mutex> lock(m);
    said.push_back(line);
  });
  zmq::context_t context(1);
  zmq::socket_t sub(context, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, "frame/alice");
  sub.set(zmq::sockopt::subscribe, "skeleton/alice");
  sub.set(zmq::sockopt::subscribe, "eos/alice");
  sub.connect(player.endpoint());
  volatile std::sig_atomic_t stop = 0;
  PlaySummary played;
  std::thread run([&] { played = player.run(stop); });
  const auto told = [&] {
    std::lock_guard<std::mutex> lock(m);
    return !said.empty();
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!told() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  {
    std::lock_guard<std::mutex> lock(m);
    ASSERT_FALSE(said.empty());
    const std::string& line = said.front();
    EXPECT_NE(line.find("3 of 6 topics not covered (frame/bob, skeleton/bob, eos/bob)"),
              std::string::npos)
        << line;
    EXPECT_NE(line.find("subscribed: 'eos/alice', 'frame/alice', 'skeleton/alice'"),
              std::string::npos)
        << line;
  }
  sub.set(zmq::sockopt::subscribe, "");  // now everything: it plays
  run.join();
  EXPECT_FALSE(played.never_started);
  EXPECT_GT(played.frames_sent, 0u);
}

// Stopped while it waits (Ctrl-C): the summary names the subjects, the
// subscribers there are get each subject's end of stream (a recorder of one
// of them was left waiting), and `play` exits 1: nothing was played.
TEST_F(ReplayCli, StoppedWhileWaitingItSaysWhoAndEndsTheStream) {
  Player player(alice_and_bob(dir_));
  zmq::context_t context(1);
  zmq::socket_t sub(context, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, "eos/alice");
  sub.set(zmq::sockopt::rcvtimeo, 5000);
  sub.connect(player.endpoint());
  volatile std::sig_atomic_t stop = 0;
  PlaySummary played;
  std::thread run([&] { played = player.run(stop); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  stop = 1;
  run.join();
  EXPECT_TRUE(played.never_started);
  const std::string line = format_summary(played);
  // Of how many: the clip's frames at play's rate.
  EXPECT_GT(played.subjects.at(0).frames_in_file, 0u);
  const std::string of = " of " + std::to_string(played.subjects.at(0).frames_in_file);
  EXPECT_NE(line.find("played alice (0" + of + " frames"), std::string::npos) << line;
  EXPECT_NE(line.find("bob (0" + of + " frames"), std::string::npos) << line;
  EXPECT_NE(line.find("stopped while waiting for subscribers, nothing sent"), std::string::npos)
      << line;
  zmq::message_t topic;
  ASSERT_TRUE(sub.recv(topic));
  EXPECT_EQ(topic.to_string(), "eos/alice");
}

// A recording with frames lost before it was made (their numbers are not in
// it) plays at its source's rate: the median step a frame number, where
// frames / span said 29.71 Hz for a 30 Hz take with 1 frame in 100 lost.
TEST_F(ReplayCli, ARecordingWithLostFramesPlaysAtItsSourcesRate) {
  io::Recording r = jo_recording(0);
  for (int i = 0; i < 40; ++i) {
    if (i == 5 || i == 6 || i == 20) continue;  // lost: 3 of 40
    v1::Frame f;
    f.set_frame_number(static_cast<std::uint64_t>(i));
    f.set_capture_time_us(1000 + i * 50000);
    for (int c = 0; c < bandai_like_skeleton().channel_count(); ++c) f.add_channels(1.0f * c);
    r.messages.push_back({io::RecordKind::kFrame, 0, f.SerializeAsString()});
  }
  io::write_file_atomic(path("lost.rsrec"), io::encode_recording(r, "lost.rsrec"));
  PlayOptions o;
  o.files = {path("lost.rsrec")};
  o.pub_endpoint = "tcp://127.0.0.1:*";
  o.speed = 0;
  o.wait_subscribers = 0;
  Player player(o);
  const volatile std::sig_atomic_t never = 0;
  const PlaySummary played = player.run(never);
  ASSERT_EQ(played.subjects.size(), 1u);
  EXPECT_EQ(played.subjects[0].frames_sent, 37u);
  EXPECT_DOUBLE_EQ(played.subjects[0].frame_rate_hz, 20.0);  // not 37 frames over 1.95 s
}

// A source whose capture times jitter and that announces no rate: the BVH's
// frame time is the median step, as every step sorted gives it.
TEST_F(ReplayCli, RepairIntoABvhTakesTheMedianStepOfJitteredStamps) {
  io::Recording r = jo_recording(0);
  std::vector<double> steps;
  std::int64_t us = 0;
  std::uint64_t number = 0;
  for (int i = 0; i < 2000; ++i) {
    const std::uint64_t numbers = i % 97 == 0 ? 2 : 1;  // a frame lost now and then
    const std::int64_t step = static_cast<std::int64_t>(numbers) * 8333 + (i * 7919) % 301 - 150;
    if (i > 0) {
      number += numbers;
      us += step;
      steps.push_back(static_cast<double>(step) / static_cast<double>(numbers) * 1e-6);
    }
    v1::Frame f;
    f.set_frame_number(number);
    f.set_capture_time_us(us);
    for (int c = 0; c < bandai_like_skeleton().channel_count(); ++c) f.add_channels(1.0f * c);
    r.messages.push_back({io::RecordKind::kFrame, 0, f.SerializeAsString()});
  }
  repaired(io::encode_recording(r, "x"), "jitter.rsrec", "jitter.bvh");
  std::sort(steps.begin(), steps.end());
  const Motion m = io::read_bvh(path("jitter.bvh"));
  EXPECT_EQ(m.frame_time_s, steps[steps.size() / 2]);
  EXPECT_GT(steps.back() - steps.front(), 250e-6);  // the stamps did jitter
}

// -o FILE.bvh: the BVH the recorder would have written of the frames kept,
// gaps filled by the frame before, frames a BVH cannot hold left out.
TEST_F(ReplayCli, RepairIntoABvhHoldsWhatRecordWouldHave) {
  io::Recording r = jo_recording(0);
  const int channels = bandai_like_skeleton().channel_count();
  const auto add = [&](std::uint64_t number, int count) {
    v1::Frame f;
    f.set_frame_number(number);
    f.set_capture_time_us(static_cast<std::int64_t>(number) * 50000);
    for (int c = 0; c < count; ++c) f.add_channels(static_cast<float>(100 * number + c));
    r.messages.push_back({io::RecordKind::kFrame, 0, f.SerializeAsString()});
  };
  for (const std::uint64_t n : {0, 1, 2, 5, 6}) add(n, channels);
  add(7, channels - 3);  // another layout
  add(4, channels);      // not after the frame before
  std::string bytes = io::encode_recording(r, "x");
  bytes.resize(bytes.size() - 10);  // and cut off
  const std::string report = repaired(bytes, "j.rsrec", "j.bvh");
  EXPECT_TRUE(has(report,
                  "5 frames (0..6) in 7 BVH rows at 20 Hz; 1 gap, 2 frame numbers missing "
                  "(2 rows filled by holding the frame before); 2 frames a BVH cannot hold"))
      << report;
  const Motion m = io::read_bvh(path("j.bvh"));
  ASSERT_EQ(m.frame_count(), 7);
  EXPECT_NEAR(m.frame_time_s, 0.05, 1e-9);
  const std::vector<int> source_frame{0, 1, 2, 2, 2, 5, 6};
  for (int row = 0; row < 7; ++row)
    for (int c = 0; c < channels; ++c)
      EXPECT_EQ(m.values(row, c), 100.0 * source_frame[static_cast<std::size_t>(row)] + c)
          << row << " " << c;
}

// A repair whose disk fills (a file-size limit stands in) leaves nothing
// beside its input, and says so without offering its own partial file to a
// repair; with room again, the same command writes the file.
TEST_F(ReplayCli, RepairThatCannotWriteLeavesNothing) {
  std::ofstream(path("in.rsrec"), std::ios::binary)
      << io::encode_recording(jo_recording(6000), "x");
  for (const char* out : {"out.rsrec", "out.bvh"}) {
    CliRun run;
    {
      test::FileSizeLimit limit;
      ASSERT_TRUE(limit.set(256 * 1024));
      run = cli({"repair", path("in.rsrec"), "-o", path(out)});
    }
    EXPECT_EQ(run.code, 1) << run.err;
    EXPECT_TRUE(has(run.err, path(out) + ": cannot write: File too large")) << run.err;
    EXPECT_TRUE(has(run.err, "; nothing was written")) << run.err;
    EXPECT_FALSE(has(run.err, "repair keeps")) << run.err;
    std::vector<std::string> left;
    for (const auto& e : fs::directory_iterator(dir_)) left.push_back(e.path().filename().string());
    std::sort(left.begin(), left.end());
    EXPECT_EQ(left, (std::vector<std::string>{"in.rsrec", "ok.bvh"})) << out;
    const CliRun again = cli({"repair", path("in.rsrec"), "-o", path(out)});
    EXPECT_EQ(again.code, 0) << again.err;
    EXPECT_TRUE(fs::exists(path(out)));
    fs::remove(path(out));
  }
}

// An output that is a pipe (or a device) is refused, --overwrite or not,
// before anything is read or recorded: as root, repair -o /dev/null
// --overwrite put a file in /dev/null's place.
TEST_F(ReplayCli, APipeAsTheOutputIsRefusedAndStaysAPipe) {
  std::ofstream(path("in.rsrec"), std::ios::binary) << io::encode_recording(jo_recording(60), "x");
  for (const char* name : {"out.rsrec", "out.bvh"}) {
    const std::string fifo = path(name);
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    const std::string why = fifo + ": is a pipe, not a file an output can be written to";
    expect_fails({"repair", path("in.rsrec"), "-o", fifo, "--overwrite"}, 1, why);
    expect_fails({"record", "--sub", "tcp://127.0.0.1:1", "-o", fifo, "--overwrite", "--format",
                  std::string(name).find(".bvh") != std::string::npos ? "bvh" : "native"},
                 1, why);
    expect_fails({"record", "--sub", "tcp://127.0.0.1:1", "-o", fifo}, 1, why);
    EXPECT_TRUE(fs::is_fifo(fifo)) << name;
  }
}

TEST_F(ReplayCli, RepairThatCannotKeepAFrameWritesNothing) {
  const auto fails = [&](const std::vector<std::string>& args, int code, const std::string& what) {
    EXPECT_EQ(expect_fails(args, code, what).out, "");
    EXPECT_FALSE(fs::exists(path("out.rsrec")));
  };
  const io::Recording r = jo_recording(3);
  std::string bytes = io::encode_recording(r, "x");
  std::ofstream(path("a.rsrec"), std::ios::binary) << bytes;
  fails({"repair", path("a.rsrec"), "-o", path("a.rsrec")}, 2, "-o must name another file");
  // An existing OUT is kept unless --overwrite: a repair must not cost another take.
  std::ofstream(path("taken.rsrec")) << "a take";
  const CliRun kept = cli({"repair", path("a.rsrec"), "-o", path("taken.rsrec")});
  EXPECT_EQ(kept.code, 1);
  EXPECT_TRUE(has(kept.err, path("taken.rsrec") + ": exists and is kept; give another name, or "
                                                  "--overwrite"))
      << kept.err;
  EXPECT_EQ(io::read_file(path("taken.rsrec")), "a take");
  const CliRun replaced =
      cli({"repair", path("a.rsrec"), "-o", path("taken.rsrec"), "--overwrite"});
  EXPECT_EQ(replaced.code, 0) << replaced.err;
  EXPECT_EQ(io::read_recording(path("taken.rsrec")).frame_count(), 3u);
  fails({"repair", path("nope.rsrec"), "-o", path("out.rsrec")}, 1, "cannot open");
  fails({"repair", path("ok.bvh"), "-o", path("out.rsrec")}, 1, "not a restyle recording");
  const CliRun no_output = cli({"repair", path("a.rsrec")});
  EXPECT_EQ(no_output.code, 2);
  EXPECT_TRUE(has(no_output.err, "--output is required")) << no_output.err;
  // The skeleton's header and checksum lost: its frames cannot be read.
  for (std::size_t k = 0; k < io::kRecordHeaderBytes; ++k) bytes[record_at(r, 0) + k] = 'z';
  std::ofstream(path("noskel.rsrec"), std::ios::binary) << bytes;
  fails({"repair", path("noskel.rsrec"), "-o", path("out.rsrec")}, 1,
        "the skeleton record was lost and the 2 frames left cannot be read without it");
  // play does not send the user to a repair that keeps nothing.
  const CliRun play =
      cli({"play", path("noskel.rsrec"), "--pub", "tcp://127.0.0.1:*", "--no-wait"});
  EXPECT_EQ(play.code, 1);
  EXPECT_TRUE(has(play.err, "unknown record kind 122")) << play.err;
  EXPECT_FALSE(has(play.err, "repair")) << play.err;
}

TEST_F(ReplayCli, PlayBadOptionsAreUsageErrors) {
  const auto usage = [&](std::vector<std::string> args, const std::string& what) {
    const CliRun r = cli(args);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_TRUE(has(r.err, what)) << r.err;
  };
  usage({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--rate", "fast"},
        "--rate must be 'native' or a frame rate in Hz, found 'fast'");
  usage({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--rate", "0"}, "--rate");
  usage({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--speed", "-1"}, "--speed");
  usage({"play", path("ok.bvh"), path("ok.bvh"), "--pub", "tcp://127.0.0.1:*"},
        "two files play as subject 'ok'");
  usage({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--subject", "a", "--subject", "b"},
        "1 file but 2 --subject names");
  usage({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--subject", "a/b"},
        "'a/b' is not a subject name");
  usage({"play", path("ok.bvh")}, "--pub");
  // "Forever" is not a drain: the deadline would overflow the clock.
  usage({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--drain", "1e10"}, "--drain");
  usage({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--drain", "-1"}, "--drain");
  PlayOptions forever;
  forever.files = {path("ok.bvh")};
  forever.pub_endpoint = "tcp://127.0.0.1:*";
  forever.drain_s = 1e10;
  EXPECT_THROW(Player{forever}, UsageError);
  const CliRun bind = cli({"play", path("ok.bvh"), "--pub", "nonsense://x", "--no-wait"});
  EXPECT_EQ(bind.code, 1);
  EXPECT_TRUE(has(bind.err, "cannot bind nonsense://x")) << bind.err;
}

TEST_F(ReplayCli, RecordIntoAFolderThatCannotBeWritten) {
  std::ofstream(path("plain")) << "a file, not a folder";
  for (const std::string& out : {path("plain") + "/sub/", path("plain") + "/x.bvh"}) {
    const CliRun r = cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", out, "--duration", "0.1"});
    EXPECT_EQ(r.code, 1) << out;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_TRUE(has(r.err, "restyle-replay: " + path("plain"))) << r.err;
  }
  const CliRun missing = cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("no/such/x.bvh")});
  EXPECT_EQ(missing.code, 1);
  EXPECT_TRUE(has(missing.err, "does not exist")) << missing.err;
  EXPECT_FALSE(fs::exists(path("no")));
  if (geteuid() != 0) {
    fs::create_directory(path("ro"));
    chmod(path("ro").c_str(), 0555);
    const CliRun r = cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("ro") + "/"});
    EXPECT_EQ(r.code, 1);
    EXPECT_TRUE(has(r.err, "cannot write into this folder")) << r.err;
  }
}

TEST_F(ReplayCli, RecordNothingLeavesNothing) {
  const CliRun r = cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("new") + "/",
                        "--subject", "a", "--subject", "b", "--duration", "0.2"});
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_TRUE(has(r.err, "nothing recorded")) << r.err;
  EXPECT_TRUE(has(r.err, "--duration")) << r.err;
  EXPECT_FALSE(fs::exists(path("new"))) << "the folder made for the recording stayed behind";
  EXPECT_EQ(files_in(dir_), (std::vector<std::string>{"ok.bvh"}));
}

TEST_F(ReplayCli, RecordBadOptions) {
  EXPECT_EQ(cli({"record", "--sub", "tcp://127.0.0.1:1"}).code, 2);  // no -o
  EXPECT_EQ(cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("x"), "--format", "fbx"}).code,
            2);
  const CliRun bad =
      cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("x"), "--subject", ""});
  EXPECT_EQ(bad.code, 2);
  EXPECT_TRUE(has(bad.err, "is not a subject name")) << bad.err;
}

// One file's format follows its extension unless --format says otherwise,
// and the two must agree: -o take.rsrec held a BVH (the default format), and
// the crash hint's repair of it wrote a native recording.
TEST_F(ReplayCli, RecordTakesTheFormatFromTheFileName) {
  expect_fails({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("a.rsrec"), "--format", "bvh"},
               2, "-o " + path("a.rsrec") + " names a native recording but --format is bvh");
  expect_fails({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("a.BVH"), "--format", "native"},
               2, "-o " + path("a.BVH") + " names a BVH but --format is native");
  for (const char* name : {"take.rsrec", "take.bvh"}) {
    const std::string socket = path("rec.sock");
    PlayOptions o;
    o.files = {path("ok.bvh")};
    o.pub_endpoint = "ipc://" + socket;
    o.speed = 0;
    o.drain_s = 5;
    Player player(o);
    volatile std::sig_atomic_t stop = 0;
    std::thread play([&] { (void)player.run(stop); });
    const CliRun r =
        cli({"record", "--sub", "ipc://" + socket, "-o", path(name), "--duration", "20"});
    stop = 1;  // should the recorder have ended before the player did
    play.join();
    EXPECT_EQ(r.code, 0) << r.err;
    const std::string head = io::read_file(path(name)).substr(0, 9);
    EXPECT_EQ(head.substr(0, 7) == "RSTYREC", std::string(name) == "take.rsrec")
        << name << ": " << head;
    EXPECT_EQ(head == "HIERARCHY", std::string(name) == "take.bvh") << name << ": " << head;
  }
}

// --subject takes one name each time: given before the files, it took them
// as names too ("1 file but 3 --subject names"). And a negative --frames is
// refused, where CLI11's strtoull made -5 into no limit.
TEST_F(ReplayCli, SubjectNamesBeforeTheFilesAndANegativeFrameLimit) {
  fs::copy_file(path("ok.bvh"), path("two.bvh"));
  const CliRun play = cli({"play", "--pub", "tcp://127.0.0.1:*", "--no-wait", "--speed", "max",
                           "--subject", "x", "--subject", "y", path("ok.bvh"), path("two.bvh")});
  EXPECT_EQ(play.code, 0) << play.err;
  EXPECT_TRUE(has(play.out, "played x (")) << play.out;
  EXPECT_TRUE(has(play.out, "), y (")) << play.out;
  const CliRun record =
      cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("never.bvh"), "--frames", "-5"});
  EXPECT_EQ(record.code, 2) << record.err;
  EXPECT_TRUE(has(record.err, "--frames: must be a finite number >= 0, not -5")) << record.err;
  EXPECT_FALSE(fs::exists(path("never.bvh")));
}

// A port past 65535 is bad usage naming it: libzmq kept its low 16 bits,
// so play --pub tcp://127.0.0.1:99999 published on :34463 and nobody heard.
TEST_F(ReplayCli, APortOutOfRangeIsBadUsage) {
  const std::string why = "port 99999 is out of range (0 to 65535";
  const CliRun play = cli({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:99999", "--no-wait"});
  EXPECT_EQ(play.code, 2) << play.err;
  EXPECT_TRUE(has(play.err, "--pub tcp://127.0.0.1:99999: " + why)) << play.err;
  const CliRun record = cli({"record", "--sub", "tcp://127.0.0.1:99999", "-o", path("never")});
  EXPECT_EQ(record.code, 2) << record.err;
  EXPECT_TRUE(has(record.err, "--sub tcp://127.0.0.1:99999: " + why)) << record.err;
  EXPECT_FALSE(fs::exists(path("never")));
  const CliRun control = cli({"control", "--control", "tcp://127.0.0.1:99999", "stats"});
  EXPECT_EQ(control.code, 2) << control.err;
  EXPECT_TRUE(has(control.err, "--control tcp://127.0.0.1:99999: " + why)) << control.err;
}

TEST_F(ReplayCli, ControlWithoutADaemon) {
  const CliRun r = cli({"control", "--control", "tcp://127.0.0.1:1", "--timeout", "0.2", "stats"});
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_TRUE(has(r.err, "no reply from tcp://127.0.0.1:1 within 0.2 s")) << r.err;
  EXPECT_EQ(cli({"control", "set-style", "--style", "x"}).code, 2);  // neither --subject nor --all
  EXPECT_EQ(cli({"control"}).code, 2);
  EXPECT_EQ(cli({"--help"}).code, 0);
  // Numbers CLI11's own checks let through: NaN, and a double past a
  // float's range (1e39 became an infinite ramp).
  const CliRun nan_timeout = cli({"control", "--timeout", "nan", "stats"});
  EXPECT_EQ(nan_timeout.code, 2);
  EXPECT_TRUE(has(nan_timeout.err, "must be a finite number > 0, not nan")) << nan_timeout.err;
  EXPECT_EQ(cli({"control", "set-style", "--all", "--style", "x", "--ramp", "1e39"}).code, 2);
  EXPECT_EQ(cli({"control", "bypass", "--all", "--on", "--ramp", "nan"}).code, 2);
  const CliRun both = cli({"control", "bypass", "--all", "--on", "--off"});
  EXPECT_EQ(both.code, 2);
  EXPECT_TRUE(has(both.err, "give --on or --off, not both")) << both.err;
  const CliRun neither = cli({"control", "bypass", "--all"});
  EXPECT_EQ(neither.code, 2);
  EXPECT_TRUE(has(neither.err, "give --on or --off")) << neither.err;
  EXPECT_FALSE(has(neither.err, "not both")) << neither.err;
  EXPECT_EQ(cli({"control", "set-style", "--all", "--style", "x", "--weight", "nan"}).code, 2);
}

// CURVE on the client commands: the two key files go together (bad usage);
// a key file that is missing or that others may read is refused naming it.
TEST_F(ReplayCli, CurveClientOptions) {
  const std::string key = path("me.key"), server = path("me.key.pub");
  (void)io::write_key_pair(key);
  const CliRun half = cli({"control", "--curve-server", server, "stats"});
  EXPECT_EQ(half.code, 2);
  EXPECT_TRUE(has(half.err, "--curve-server requires --curve-key")) << half.err;
  const CliRun half_record =
      cli({"record", "--sub", "tcp://127.0.0.1:1", "-o", path("x"), "--curve-key", key});
  EXPECT_EQ(half_record.code, 2);
  EXPECT_TRUE(has(half_record.err, "--curve-key requires --curve-server")) << half_record.err;
  EXPECT_FALSE(fs::exists(path("x")));
  const CliRun missing =
      cli({"control", "--curve-server", path("none.pub"), "--curve-key", key, "stats"});
  EXPECT_EQ(missing.code, 1);
  EXPECT_EQ(lines(missing.err), 1) << missing.err;
  EXPECT_TRUE(has(missing.err, "key file " + path("none.pub") + ": cannot open")) << missing.err;
  ::chmod(key.c_str(), 0644);
  const CliRun loose = cli({"control", "--control", "tcp://127.0.0.1:1", "--timeout", "0.2",
                            "--curve-server", server, "--curve-key", key, "stats"});
  EXPECT_EQ(loose.code, 1);
  EXPECT_EQ(lines(loose.err), 1) << loose.err;
  EXPECT_TRUE(has(loose.err, "key file " + key + ": has mode 0644")) << loose.err;
}

// CURVE on play: the key pair and the client folder go together (bad
// usage); a missing or loose key file and an empty folder are refused naming
// them, before anything is bound.
TEST_F(ReplayCli, PlayCurveOptions) {
  const std::string key = path("player.key"), clients = path("clients");
  (void)io::write_key_pair(key);
  fs::create_directory(clients);
  ::chmod(clients.c_str(), 0755);
  const CliRun half = cli(
      {"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--no-wait", "--curve-secret", key});
  EXPECT_EQ(half.code, 2);
  EXPECT_TRUE(has(half.err, "--curve-secret requires --curve-clients")) << half.err;
  const auto refused = [&](const std::string& secret, const std::string& what) {
    const CliRun r = cli({"play", path("ok.bvh"), "--pub", "tcp://127.0.0.1:*", "--no-wait",
                          "--curve-secret", secret, "--curve-clients", clients});
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_TRUE(has(r.err, what)) << r.err;
  };
  refused(path("none.key"), "key file " + path("none.key") + ": cannot open");
  refused(key, "client key folder " + clients + ": holds no key");
  (void)io::write_key_pair(path("daemon.key"));
  fs::copy_file(path("daemon.key.pub"), clients + "/daemon.pub");
  ::chmod(key.c_str(), 0644);
  refused(key, "key file " + key + ": has mode 0644");
}

}  // namespace
}  // namespace restyle::replay
