// SPDX-License-Identifier: MIT
// The hostile-input matrix (issue 6): two well-behaved performers stream a
// walk while, interleaved with them, every bad kind of input arrives: bytes
// that do not decode (as a frame, a skeleton, an end of stream), frames of a
// subject with no skeleton and of the right subject with the wrong skeleton
// id, wrong channel counts, NaN and Inf, frame numbers repeated and going
// backwards, capture times going backwards, zero-length parts (an empty
// payload, an empty subject, a missing payload part), an invalid skeleton,
// messages over the size limit (from a second source, whose connection the
// daemon drops and re-opens), and a flood of new subject names. The same two
// performers are also run alone (the clean run). Asserted: the daemon stays
// up; every decodable frame gives exactly one frame out; the good subjects'
// outputs are those of the clean run value for value, bit for bit; each bad
// kind is counted under its own reason; the tracked subjects stay within
// max_subjects, the flood evicting the longest idle and never the performers.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <deque>
#include <limits>
#include <map>

#include "live_fixture.hpp"

namespace restyle {
namespace {

using namespace live_test;

constexpr int kSteps = 240;        // 8 s of walk at 30 fps, each performer
constexpr int kHostileEvery = 4;   // a batch of every bad kind every 4th step
constexpr int kFloodPerBatch = 4;  // new subject names per batch
constexpr int kMaxSubjects = 8;
constexpr int kOversizedRounds = 3;

struct Out {
  std::uint64_t number = 0;
  std::string channels;  // the floats' bytes: compared bit for bit
  int status = 0, reason = 0;
  float weight = 0, phase = 0;
  std::string action, style;
};

Out out_of(const v1::Frame& f) {
  Out o;
  o.number = f.frame_number();
  o.channels.assign(reinterpret_cast<const char*>(f.channels().data()),
                    static_cast<std::size_t>(f.channels_size()) * sizeof(float));
  o.status = f.status();
  o.reason = f.pass_reason();
  o.weight = f.weight();
  o.phase = f.phase();
  o.action = f.action();
  o.style = f.style();
  return o;
}

struct RunResult {
  std::vector<Out> alice, bob;                // the good frames' outputs, in order
  std::map<int, std::uint64_t> reasons_seen;  // pass_reason of every frame out
  std::uint64_t frames_out_seen = 0;          // of the frames sent in the run (not the probes)
  // The handshake's probe frames that came out: one, or more when one was
  // resent before the first came back (a loaded machine).
  std::uint64_t probes_seen = 0;
  std::uint64_t decodable_frames_sent = 0;
  std::uint64_t oversized_sent = 0;
  v1::Stats stats;
  std::vector<std::string> subjects;  // tracked at the end
  std::uint64_t max_tracked = 0;      // the most seen in a list reply
};

// The performers' frames in the plain encoding every protobuf writer gives,
// which the daemon reads in place (io/frame_wire.hpp), or in encodings only
// protobuf's own parser takes (a field repeated, the channels unpacked).
enum class Encoding { kPlain, kOther };

std::string encode(const v1::Frame& f, Encoding e, int n) {
  if (e == Encoding::kPlain) return f.SerializeAsString();
  if (n % 2 == 0) return f.SerializeAsString() + std::string("\x08\x01", 2);  // version again
  v1::Frame g = f;
  g.clear_channels();
  std::string bytes = g.SerializeAsString();
  for (float v : f.channels()) {  // field 7 as one fixed32 record per value
    char rec[5] = {0x3d};
    std::memcpy(rec + 1, &v, sizeof v);
    bytes.append(rec, sizeof rec);
  }
  return bytes;
}

class MatrixRun {
 public:
  MatrixRun(const std::string& model, bool hostile, Encoding encoding = Encoding::kPlain)
      : hostile_(hostile), encoding_(encoding) {
    for (zmq::socket_t* s : {&good_, &evil_}) {
      s->set(zmq::sockopt::linger, 0);
      s->set(zmq::sockopt::sndhwm, 100000);
      s->bind("tcp://127.0.0.1:*");
    }
    daemon::DaemonConfig c = loopback_config(
        model, {good_.get(zmq::sockopt::last_endpoint), evil_.get(zmq::sockopt::last_endpoint)});
    c.max_subjects = kMaxSubjects;
    c.max_message_bytes = 64 * 1024;
    daemon_ = std::make_unique<RunningDaemon>(c);
    sink_.set(zmq::sockopt::linger, 0);
    sink_.set(zmq::sockopt::rcvhwm, 100000);
    sink_.set(zmq::sockopt::subscribe, "");
    sink_.connect((*daemon_)->pub_endpoint());
    control_.set(zmq::sockopt::linger, 0);
    control_.connect((*daemon_)->control_endpoint());
  }

  RunResult go() {
    const Motion a = walk(kSteps / 30.0, 0, 1.0, 3);
    const Motion b = walk(kSteps / 30.0, 60, 0.9, 4);
    handshake(a.skeleton);
    for (int i = 0; i < kSteps; ++i) {
      const std::uint64_t n = 10 + 10 * static_cast<std::uint64_t>(i);
      const std::int64_t t = kEpochUs + i * 33333;
      send_frame(good_, "alice", frame_of(a, i, n, t), true);
      send_frame(good_, "bob", frame_of(b, i, n, t), true);
      if (hostile_ && i % kHostileEvery == 1) batch(a, i, n, t);
      if (hostile_ && i % 80 == 40) oversized();
      drain();
      if (::testing::Test::HasFatalFailure()) return std::move(result_);
    }
    v1::ControlRequest list;
    list.mutable_list();
    const auto reply = request(control_, list);
    EXPECT_TRUE(reply.has_value()) << "the daemon did not answer after the run";
    if (reply)
      for (const auto& s : reply->subjects()) result_.subjects.push_back(s.subject());
    auto st = request(control_, stats_request());
    EXPECT_TRUE(st.has_value());
    // A probe resent in the handshake may still be on its way out.
    const auto deadline = Clock::now() + 2s;
    while (st && st->stats().frames_out() > result_.frames_out_seen + result_.probes_seen &&
           Clock::now() < deadline) {
      auto m = receive(sink_, 20ms);
      if (m && m->topic == "frame/probe") ++result_.probes_seen;
    }
    if (st) result_.stats = st->stats();
    return std::move(result_);
  }

 private:
  // Both sources connected: the performers' skeletons come back out, and a
  // probe frame sent on the second source comes out (the same in both runs).
  void handshake(const Skeleton& s) {
    const auto deadline = Clock::now() + 5s;
    bool alice = false, bob = false, probe = false;
    v1::Frame p;
    p.set_frame_number(1);
    p.add_channels(0);
    const std::string probe_payload = p.SerializeAsString();
    while (!(alice && bob && probe) && Clock::now() < deadline) {
      if (!alice) send(good_, io::skeleton_topic("alice"), skeleton_payload("alice", s));
      if (!bob) send(good_, io::skeleton_topic("bob"), skeleton_payload("bob", s));
      if (!probe) send(evil_, io::frame_topic("probe"), probe_payload);
      const auto until = Clock::now() + 50ms;
      while (Clock::now() < until) {
        auto m = receive(sink_, 10ms);
        if (!m) continue;
        alice = alice || m->topic == "skeleton/alice";
        bob = bob || m->topic == "skeleton/bob";
        if (m->topic == "frame/probe") {
          probe = true;
          ++result_.probes_seen;
        }
      }
    }
    ASSERT_TRUE(alice && bob && probe) << "the sources never connected";
  }

  void send(zmq::socket_t& s, const std::string& topic, const std::string& payload) {
    ASSERT_TRUE(io::send_envelope(s, topic, payload));
  }

  void send_frame(zmq::socket_t& s, const std::string& subject, const v1::Frame& f, bool good) {
    send(s, io::frame_topic(subject),
         good ? encode(f, encoding_, encoded_++) : f.SerializeAsString());
    ++result_.decodable_frames_sent;
    ++expected_;
    if (subject == "alice" || subject == "bob") pending_[subject].push_back(good);
  }

  // Every bad kind once; the good performers' topics carry most of them.
  void batch(const Motion& a, int i, std::uint64_t n, std::int64_t t) {
    const std::string junk("\xff\xff\xff\xff\x0f", 5);
    send(good_, io::frame_topic("alice"), junk);                // undecodable_frame
    send(good_, io::skeleton_topic("bob"), junk);               // undecodable_skeleton
    send(good_, io::eos_topic("alice"), junk);                  // undecodable_eos
    send_frame(good_, "mallory", frame_of(a, i, n, t), false);  // unknown_skeleton: none announced
    v1::Frame f = frame_of(a, i, n + 1, t + 1);
    f.set_skeleton_id(f.skeleton_id() ^ 1);
    send_frame(good_, "alice", f, false);  // unknown_skeleton: another layout
    f = frame_of(a, i, n + 1, t + 1);
    f.mutable_channels()->Truncate(5);
    send_frame(good_, "alice", f, false);  // channel_count
    f = frame_of(a, i, n + 2, t + 2);
    f.set_channels(7, std::numeric_limits<float>::quiet_NaN());
    f.set_channels(8, -std::numeric_limits<float>::infinity());
    send_frame(good_, "alice", f, false);                                // bad_values
    send_frame(good_, "alice", frame_of(a, i, n + 2, t + 3), false);     // frame_number: repeated
    send_frame(good_, "bob", frame_of(a, i, n - 5, t + 3), false);       // frame_number: backwards
    send_frame(good_, "alice", frame_of(a, i, n + 3, t - 1000), false);  // time_backwards
    send(good_, io::frame_topic("alice"), "");  // zero-length payload: channel_count
    ++result_.decodable_frames_sent;
    ++expected_;
    pending_["alice"].push_back(false);
    send(good_, "frame/", frame_of(a, i, n, t).SerializeAsString());  // empty subject: bad_envelope
    ASSERT_TRUE(good_.send(zmq::buffer(std::string("frame/alice")), zmq::send_flags::none));
    // ^ one part, no payload: bad_envelope
    v1::SkeletonUpdate bad;
    bad.set_subject("mallory");
    io::skeleton_to_proto(a.skeleton, bad.mutable_skeleton());
    bad.mutable_skeleton()->mutable_joints(3)->set_parent(9);  // skeletons_rejected
    send(good_, io::skeleton_topic("mallory"), bad.SerializeAsString());
    for (int k = 0; k < kFloodPerBatch; ++k)  // the flood
      send_frame(good_, "flood-" + std::to_string(flood_++), frame_of(a, i, n, t), false);
  }

  // A frame over the limit on the second source, resent until the daemon has
  // counted it (a send while the dropped connection is re-opening is lost).
  void oversized() {
    v1::Frame big;
    big.set_frame_number(1);
    for (int k = 0; k < 20000; ++k) big.add_channels(1.0f);
    const std::string payload = big.SerializeAsString();
    const std::uint64_t before = count(stats().dropped(), "oversized");
    const auto deadline = Clock::now() + 5s;
    while (Clock::now() < deadline) {
      send(evil_, io::frame_topic("mallory"), payload);
      ++result_.oversized_sent;
      const auto until = Clock::now() + 300ms;
      while (Clock::now() < until)
        if (count(stats().dropped(), "oversized") > before) return;
    }
    ADD_FAILURE() << "the oversized frame was never counted";
  }

  v1::Stats stats() {
    const auto r = request(control_, stats_request());
    EXPECT_TRUE(r.has_value());
    return r ? r->stats() : v1::Stats{};
  }

  void tally(const Message& m) {
    v1::Frame f;
    ASSERT_TRUE(f.ParseFromString(m.payload));
    ++result_.frames_out_seen;
    ++result_.reasons_seen[f.pass_reason()];
    const std::string subject = m.topic.substr(6);
    auto it = pending_.find(subject);
    if (it == pending_.end()) return;
    ASSERT_FALSE(it->second.empty()) << "an unexpected frame of " << subject;
    const bool good = it->second.front();
    it->second.pop_front();
    if (good) (subject == "alice" ? result_.alice : result_.bob).push_back(out_of(f));
  }

  // Until every frame sent so far has come out.
  void drain() {
    const auto deadline = Clock::now() + 5s;
    while (result_.frames_out_seen < expected_ && Clock::now() < deadline) {
      auto m = receive(sink_, 20ms);
      if (m && m->topic == "frame/probe")
        ++result_.probes_seen;  // a resent probe of the handshake
      else if (m && m->topic.rfind("frame/", 0) == 0)
        tally(*m);
    }
    ASSERT_EQ(result_.frames_out_seen, expected_) << "frames lost";
  }

  bool hostile_;
  Encoding encoding_;
  int encoded_ = 0;
  zmq::context_t context_{1};
  zmq::socket_t good_{context_, zmq::socket_type::pub};
  zmq::socket_t evil_{context_, zmq::socket_type::pub};
  zmq::socket_t sink_{context_, zmq::socket_type::sub};
  zmq::socket_t control_{context_, zmq::socket_type::req};
  std::unique_ptr<RunningDaemon> daemon_;
  std::map<std::string, std::deque<bool>> pending_;  // per performer: is the next output good?
  std::uint64_t expected_ = 0;                       // frames sent in the run
  int flood_ = 0;
  RunResult result_;
};

std::uint64_t delta(const RunResult& h, const RunResult& c, const std::string& reason) {
  return count(h.stats.passed_through(), reason) - count(c.stats.passed_through(), reason);
}

// The performers' outputs of two runs, value for value, bit for bit.
void expect_same_performers(const RunResult& clean, const RunResult& other_run) {
  ASSERT_EQ(clean.alice.size(), static_cast<std::size_t>(kSteps));
  ASSERT_EQ(clean.bob.size(), static_cast<std::size_t>(kSteps));
  ASSERT_EQ(other_run.alice.size(), clean.alice.size());
  ASSERT_EQ(other_run.bob.size(), clean.bob.size());
  int restyled = 0;
  for (const auto* pair : {&clean.alice, &clean.bob}) {
    const auto& other = pair == &clean.alice ? other_run.alice : other_run.bob;
    for (std::size_t i = 0; i < pair->size(); ++i) {
      const Out& c = (*pair)[i];
      const Out& h = other[i];
      SCOPED_TRACE("frame " + std::to_string(c.number));
      EXPECT_EQ(h.number, c.number);
      EXPECT_TRUE(h.channels == c.channels) << "channels differ from the clean run";
      EXPECT_EQ(h.status, c.status);
      EXPECT_EQ(h.reason, c.reason);
      EXPECT_EQ(std::memcmp(&h.weight, &c.weight, sizeof(float)), 0);
      EXPECT_EQ(std::memcmp(&h.phase, &c.phase, sizeof(float)), 0);
      EXPECT_EQ(h.action, c.action);
      EXPECT_EQ(h.style, c.style);
      restyled += c.status == v1::FRAME_STATUS_RESTYLED;
      if (::testing::Test::HasFailure()) return;
    }
  }
  // The comparison means something only if the filter was at work.
  EXPECT_GT(restyled, kSteps) << "fewer than half the performers' frames were restyled";
}

TEST(HostileInput, GoodSubjectsAreUntouchedAndEveryBadKindIsCounted) {
  const std::string model = write_walk_library("hostile");
  const RunResult clean = MatrixRun(model, false).go();
  ASSERT_FALSE(::testing::Test::HasFailure());
  const RunResult hostile = MatrixRun(model, true).go();
  ASSERT_FALSE(::testing::Test::HasFailure());

  // The performers: every good frame came out, value for value.
  expect_same_performers(clean, hostile);
  if (::testing::Test::HasFailure()) return;

  // One in, one out, nothing lost, and the books balance, in both runs.
  for (const RunResult* r : {&clean, &hostile}) {
    EXPECT_GE(r->probes_seen, 1u);
    EXPECT_EQ(r->stats.frames_out(), r->frames_out_seen + r->probes_seen);
    EXPECT_EQ(r->frames_out_seen, r->decodable_frames_sent);
    EXPECT_EQ(r->stats.frames_in(), r->stats.frames_out() + r->stats.frames_dropped());
    EXPECT_EQ(r->stats.frames_out(), r->stats.frames_restyled() + r->stats.frames_passed_through());
    std::uint64_t seen_passed = 0;
    for (const auto& [reason, n] : r->reasons_seen)
      if (reason != v1::PASS_REASON_NONE) seen_passed += n;
    EXPECT_EQ(seen_passed + r->probes_seen, r->stats.frames_passed_through());  // unknown skeleton
  }
  EXPECT_EQ(count(clean.stats.dropped(), "oversized"), 0u);
  EXPECT_TRUE(clean.stats.dropped().empty());

  // Each bad kind under its own reason.
  const std::uint64_t batches = (kSteps + kHostileEvery - 2) / kHostileEvery;
  const v1::Stats& h = hostile.stats;
  EXPECT_EQ(count(h.dropped(), "undecodable_frame"), batches);
  EXPECT_EQ(h.frames_dropped(), batches);
  EXPECT_EQ(count(h.dropped(), "undecodable_skeleton"), batches);
  EXPECT_EQ(count(h.dropped(), "undecodable_eos"), batches);
  EXPECT_EQ(count(h.dropped(), "bad_envelope"), 2 * batches);  // empty subject, missing part
  EXPECT_GE(count(h.dropped(), "oversized"), static_cast<std::uint64_t>(kOversizedRounds));
  EXPECT_LE(count(h.dropped(), "oversized"), hostile.oversized_sent);
  EXPECT_EQ(delta(hostile, clean, "unknown_skeleton") + clean.probes_seen,
            (2 + kFloodPerBatch) * batches + hostile.probes_seen);
  EXPECT_EQ(delta(hostile, clean, "channel_count"), 2 * batches);  // 5 values, zero-length
  EXPECT_EQ(delta(hostile, clean, "bad_values"), batches);
  EXPECT_EQ(delta(hostile, clean, "frame_number"), 2 * batches);  // repeated, backwards
  EXPECT_EQ(delta(hostile, clean, "time_backwards"), batches);
  EXPECT_EQ(h.skeletons_rejected(), batches);
  EXPECT_EQ(clean.stats.skeletons_rejected(), 0u);

  // The flood is bounded; the performers were never evicted.
  EXPECT_LE(hostile.subjects.size(), static_cast<std::size_t>(kMaxSubjects));
  EXPECT_GE(h.subjects_evicted(), kFloodPerBatch * batches - kMaxSubjects);
  EXPECT_EQ(clean.stats.subjects_evicted(), 0u);
  EXPECT_NE(std::find(hostile.subjects.begin(), hostile.subjects.end(), "alice"),
            hostile.subjects.end());
  EXPECT_NE(std::find(hostile.subjects.begin(), hostile.subjects.end(), "bob"),
            hostile.subjects.end());
  std::printf(
      "hostile matrix: %llu bad messages and frames survived (%llu frames in, %llu out, %llu "
      "dropped, %llu subjects evicted, %llu oversized connections dropped); %d good frames "
      "identical to the clean run, 0 lost\n",
      static_cast<unsigned long long>(
          h.frames_in() - clean.stats.frames_in() + count(h.dropped(), "undecodable_skeleton") +
          count(h.dropped(), "undecodable_eos") + count(h.dropped(), "bad_envelope") +
          count(h.dropped(), "oversized") + h.skeletons_rejected()),
      static_cast<unsigned long long>(h.frames_in()),
      static_cast<unsigned long long>(h.frames_out()),
      static_cast<unsigned long long>(h.frames_dropped()),
      static_cast<unsigned long long>(h.subjects_evicted()),
      static_cast<unsigned long long>(count(h.dropped(), "oversized")), 2 * kSteps);
}

// The daemon reads the plain encoding in place and hands any other to
// protobuf's parser: the same frames in other encodings give the same output.
TEST(HostileInput, OtherEncodingsOfTheGoodFramesGiveTheSameOutput) {
  const std::string model = write_walk_library("hostile-encodings");
  const RunResult plain = MatrixRun(model, false).go();
  ASSERT_FALSE(::testing::Test::HasFailure());
  const RunResult other = MatrixRun(model, false, Encoding::kOther).go();
  ASSERT_FALSE(::testing::Test::HasFailure());
  expect_same_performers(plain, other);
  EXPECT_EQ(other.stats.frames_dropped(), 0u);
}

}  // namespace
}  // namespace restyle
