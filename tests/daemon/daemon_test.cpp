// SPDX-License-Identifier: MIT
// The stream protocol helpers and the daemon over real sockets on loopback.
// Every wait is a zmq::poll with a timeout; nothing sleeps but the paced
// source of ControlIsAnsweredWhileFramesKeepComing.
#include "restyle/daemon/daemon.hpp"

#include <gtest/gtest.h>
#include <pthread.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <new>
#include <optional>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "daemon/control_request.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/stream.hpp"
#include "support/test_support.hpp"

// Counts the C++ allocations of threads that opt in (the daemon's), to prove
// that the frame path allocates nothing once a subject is warm.
namespace {
thread_local bool t_count_allocations = false;
std::atomic<std::uint64_t> g_allocations{0};
}  // namespace

// Out of line, so that GCC does not pair an inlined malloc/free with new/delete
// at the call sites and warn (-Wmismatched-new-delete).
[[gnu::noinline]] void* operator new(std::size_t size) {
  if (t_count_allocations) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }
// The nothrow and array forms too (libzmq allocates with new (std::nothrow)):
// otherwise a sanitizer's own operator new pairs with the free() above.
[[gnu::noinline]] void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  if (t_count_allocations) g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size ? size : 1);
}
[[gnu::noinline]] void* operator new[](std::size_t size) { return operator new(size); }
[[gnu::noinline]] void* operator new[](std::size_t size, const std::nothrow_t& nt) noexcept {
  return operator new(size, nt);
}
[[gnu::noinline]] void operator delete[](void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

namespace restyle {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// ---------------------------------------------------------------------------
// A small library built in code: three joints, one action "walk" with one
// offset "elderly".

Joint joint(const std::string& name, int parent, std::vector<Channel> channels, int first) {
  Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = {0, parent < 0 ? 90.0 : 10.0, 0};
  j.channels = std::move(channels);
  j.first_channel = first;
  return j;
}

Skeleton test_skeleton() {
  Skeleton s;
  s.joints = {joint("Hips", -1,
                    {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                     Channel::kZrotation, Channel::kXrotation, Channel::kYrotation},
                    0),
              joint("Spine", 0, {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation}, 6),
              joint("Head", 1, {Channel::kXrotation, Channel::kYrotation, Channel::kZrotation}, 9)};
  s.joints[2].has_end_site = true;
  s.joints[2].end_site = {0, 5, 0};
  return s;
}

StyleLibrary test_library() {
  StyleLibrary lib;
  lib.skeleton = test_skeleton();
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

std::string write_library(const std::string& tag) {
  const std::string path = test::temp_dir(tag) + "/lib.rslib";
  io::save_library(path, test_library());
  return path;
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string hex(std::string_view bytes) {
  std::string out;
  char b[4];
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    std::snprintf(b, sizeof b, "%02x", static_cast<unsigned char>(bytes[i]));
    out += b;
    if (i + 1 < bytes.size()) out += (i % 16 == 15) ? '\n' : ' ';
  }
  return out;
}

// ---------------------------------------------------------------------------
// Stream helpers.

TEST(StreamSkeleton, RoundTripsThroughProto) {
  const Skeleton s = test_skeleton();
  v1::Skeleton p;
  io::skeleton_to_proto(s, &p);
  EXPECT_EQ(p.layout_id(), s.layout_id());
  const Skeleton back = io::skeleton_from_proto(p);
  ASSERT_EQ(back.joints.size(), s.joints.size());
  for (std::size_t i = 0; i < s.joints.size(); ++i) {
    EXPECT_EQ(back.joints[i].name, s.joints[i].name);
    EXPECT_EQ(back.joints[i].parent, s.joints[i].parent);
    EXPECT_EQ(back.joints[i].channels, s.joints[i].channels);
    EXPECT_EQ(back.joints[i].first_channel, s.joints[i].first_channel);
    EXPECT_EQ(back.joints[i].offset, s.joints[i].offset);
  }
  EXPECT_EQ(back.layout_id(), s.layout_id());
}

void expect_rejected(const v1::Skeleton& p, const std::string& fragment) {
  try {
    io::skeleton_from_proto(p);
    ADD_FAILURE() << "accepted; expected an error containing: " << fragment;
  } catch (const io::StreamError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(StreamSkeleton, RejectsBadParentsAndChannelLayouts) {
  v1::Skeleton good;
  io::skeleton_to_proto(test_skeleton(), &good);
  good.set_layout_id(0);  // the checks below change the layout
  {
    v1::Skeleton p = good;
    p.mutable_joints(2)->set_parent(2);
    expect_rejected(p, "joint 2 (Head): parent 2 is not an earlier joint");
  }
  {
    v1::Skeleton p = good;
    p.mutable_joints(0)->set_parent(1);
    expect_rejected(p, "must be a root");
  }
  {
    v1::Skeleton p = good;
    p.mutable_joints(1)->set_channels(1, static_cast<v1::Channel>(42));
    expect_rejected(p, "channel code 42");
  }
  {
    v1::Skeleton p = good;
    p.mutable_joints(1)->set_channels(1, v1::CHANNEL_Z_ROTATION);
    expect_rejected(p, "Zrotation is listed twice");
  }
  {
    v1::Skeleton p = good;
    p.mutable_joints(2)->set_name("Spine");
    expect_rejected(p, "used twice");
  }
  {
    v1::Skeleton p = good;
    p.set_layout_id(12345);
    expect_rejected(p, "does not match its joints");
  }
  expect_rejected(v1::Skeleton{}, "no joints");
}

TEST(StreamTopic, ParsesEnvelopes) {
  EXPECT_EQ(io::frame_topic("alice"), "frame/alice");
  const io::Topic f = io::parse_topic("frame/alice");
  EXPECT_EQ(f.kind, io::TopicKind::kFrame);
  EXPECT_EQ(f.subject, "alice");
  EXPECT_EQ(io::parse_topic("skeleton/bob").kind, io::TopicKind::kSkeleton);
  EXPECT_EQ(io::parse_topic("eos/bob").kind, io::TopicKind::kEos);
  EXPECT_EQ(io::parse_topic("frame/").kind, io::TopicKind::kUnknown);
  EXPECT_EQ(io::parse_topic("frame/a/b").kind, io::TopicKind::kUnknown);
  EXPECT_EQ(io::parse_topic("pose/alice").kind, io::TopicKind::kUnknown);
  EXPECT_EQ(io::parse_topic("frame/" + std::string(65, 'x')).kind, io::TopicKind::kUnknown);
}

// libzmq's REP judges whether a reply will fit when it takes the request in,
// from the count of replies its connection has taken off, which reaches the
// socket as a command every 8 replies (half the high-water mark of 16). The
// socket reads its commands when asked for its events, when it finds no
// request waiting, every 100th receive, and on a send once a millisecond or
// so. Here a client sends 64 requests at once (fewer than 100) and each
// reply is taken before the next request is received: a socket that only
// receives waiting requests and sends within that millisecond reads none,
// and drops its 17th reply without an error, though every reply before it
// has long been taken. io::recv_request reads them first. (A plain receive
// lost a reply in 10 runs of 10 on an idle machine; where 16 round trips
// take longer than the millisecond, a send reads the commands and the old
// code passes too.)
TEST(StreamRequest, RepliesAreNotDroppedAsIfTheConnectionWereFull) {
  zmq::context_t context{1};
  zmq::socket_t rep{context, zmq::socket_type::rep};
  rep.set(zmq::sockopt::linger, 0);
  rep.set(zmq::sockopt::sndhwm, 16);  // the daemon's control socket's
  rep.set(zmq::sockopt::rcvhwm, 16);
  rep.bind("tcp://127.0.0.1:*");
  zmq::socket_t client{context, zmq::socket_type::dealer};
  client.set(zmq::sockopt::linger, 0);
  client.connect(rep.get(zmq::sockopt::last_endpoint));
  constexpr int kRequests = 64;
  for (int k = 0; k < kRequests; ++k) {
    client.send(zmq::message_t(), zmq::send_flags::sndmore);  // REQ's empty delimiter
    client.send(zmq::buffer(std::to_string(k)), zmq::send_flags::none);
  }
  zmq::pollitem_t reply_waiting{client.handle(), 0, ZMQ_POLLIN, 0};
  for (int k = 0; k < kRequests; ++k) {
    const std::string text = std::to_string(k);
    zmq::message_t request;
    bool received = io::recv_request(rep, request);
    if (!received) {  // not here yet (that receive has read the commands anyway)
      zmq::pollitem_t request_waiting{rep.handle(), 0, ZMQ_POLLIN, 0};
      received = zmq::poll(&request_waiting, 1, 3s) == 1 && io::recv_request(rep, request);
    }
    ASSERT_TRUE(received) << "request " << k << " never came";
    ASSERT_EQ(request.to_string(), text);
    ASSERT_TRUE(rep.send(zmq::buffer(text), zmq::send_flags::dontwait));
    ASSERT_EQ(zmq::poll(&reply_waiting, 1, 3s), 1) << "the reply to request " << k << " was lost";
    zmq::message_t delimiter, body;
    ASSERT_TRUE(client.recv(delimiter));
    ASSERT_TRUE(client.recv(body));
    EXPECT_EQ(body.to_string(), text);
  }
}

// A signal while the daemon binds and connects (a SIGHUP as it starts)
// interrupts libzmq's look at its command queue with EINTR; the daemon makes
// the call again instead of failing to start. A handler without SA_RESTART
// and a thread sending it every 20 us, through 200 starts.
TEST(DaemonStart, SignalsWhileStartingDoNotStopIt) {
  const std::string model = write_library("signals");
  const test::SignalStorm storm;
  ASSERT_TRUE(storm.installed());
  for (int i = 0; i < 200; ++i) {
    daemon::DaemonConfig c;
    c.model_path = model;
    const std::string tag = std::to_string(i);
    c.sub_endpoints = {"inproc://signals-in-" + tag};
    c.pub_endpoint = "inproc://signals-out-" + tag;
    c.control_endpoint = "inproc://signals-control-" + tag;
    try {
      daemon::Daemon d(c);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "start " << i << " failed: " << e.what();
      break;
    }
  }
}

// valid_subject() reads 8 bytes a step; every length, every position and every
// byte value there against the rule itself: no '/', no NUL, 1 to 64 bytes,
// UTF-8 (a lone byte of 0x80 or more never is).
TEST(StreamTopic, SubjectRuleHoldsAtEveryPositionAndByte) {
  for (std::size_t n = 0; n <= io::kMaxSubjectBytes + 1; ++n) {
    std::string name(n, 'a');
    for (std::size_t i = 0; i < n; ++i) name[i] = static_cast<char>('a' + (i * 7) % 26);
    EXPECT_EQ(io::valid_subject(name), n >= 1 && n <= io::kMaxSubjectBytes) << n;
    for (std::size_t at = 0; at < n; ++at) {
      const char kept = name[at];
      for (int b = 0; b < 256; ++b) {
        name[at] = static_cast<char>(b);
        const bool expected = n <= io::kMaxSubjectBytes && b != '/' && b != 0 && b < 0x80;
        ASSERT_EQ(io::valid_subject(name), expected)
            << "length " << n << ", byte " << b << " at " << at;
      }
      name[at] = kept;
    }
  }
  // Two separators, neither in the last word.
  EXPECT_FALSE(io::valid_subject("ab/defghijklmnopq"));
  EXPECT_FALSE(io::valid_subject(std::string_view("abcdefgh\0jklmnopq", 17)));
}

// UTF-8 as RFC 3629 has it: every scalar value is a valid name, at every
// offset across the 8-byte words; surrogates, overlong forms, values past
// U+10FFFF and cut sequences are not (a consumer's protobuf refuses them:
// a file named "\xff\xfe.bvh" played frames every renderer dropped).
std::string utf8_of(std::uint32_t cp) {
  std::string s;
  if (cp < 0x80) {
    s += static_cast<char>(cp);
  } else if (cp < 0x800) {
    s += static_cast<char>(0xc0 | (cp >> 6));
    s += static_cast<char>(0x80 | (cp & 0x3f));
  } else if (cp < 0x10000) {
    s += static_cast<char>(0xe0 | (cp >> 12));
    s += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    s += static_cast<char>(0x80 | (cp & 0x3f));
  } else {
    s += static_cast<char>(0xf0 | (cp >> 18));
    s += static_cast<char>(0x80 | ((cp >> 12) & 0x3f));
    s += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    s += static_cast<char>(0x80 | (cp & 0x3f));
  }
  return s;
}

TEST(StreamTopic, SubjectsAreUtf8) {
  for (std::uint32_t cp = 1; cp <= 0x10ffff; cp += (cp < 0x3000 ? 1 : 97)) {
    if (cp == '/') continue;
    const bool surrogate = cp >= 0xd800 && cp <= 0xdfff;
    const std::string c = utf8_of(cp);
    for (std::size_t pad = 0; pad < 12; ++pad) {
      const std::string name = std::string(pad, 'a') + c + "z";
      ASSERT_EQ(io::valid_subject(name), !surrogate) << "U+" << std::hex << cp << " after " << pad;
      // The sequence cut short, at the end of the name.
      if (c.size() > 1)
        ASSERT_FALSE(io::valid_subject(std::string(pad, 'a') + c.substr(0, c.size() - 1)))
            << "U+" << std::hex << cp << " cut, after " << pad;
    }
  }
  for (const char* bad :
       {"\xc0\x80", "\xc1\xbf", "\xe0\x80\x80", "\xe0\x9f\xbf", "\xf0\x80\x80\x80",
        "\xf0\x8f\xbf\xbf", "\xf4\x90\x80\x80", "\xf5\x80\x80\x80", "\xff", "\xfe", "\x80", "\xbf",
        "\xe2\x28\xa1", "\xc3\x28"})
    EXPECT_FALSE(io::valid_subject(std::string("alice-") + bad + "-xyzw")) << bad;
  EXPECT_TRUE(io::valid_subject("Zoë"));
  EXPECT_TRUE(io::valid_subject("舞者-01"));
  EXPECT_TRUE(io::valid_subject("dancer-\xf0\x9f\x92\x83-take-2"));  // U+1F483
  // parse_topic says unknown for such a topic: the daemon drops it as a
  // bad envelope rather than republishing a name no consumer can read.
  EXPECT_EQ(io::parse_topic("frame/\xff\xfe").kind, io::TopicKind::kUnknown);
  EXPECT_EQ(io::parse_topic("frame/Zoë").kind, io::TopicKind::kFrame);
}

// The byte-level example in docs/PROTOCOL.md is this message; the test keeps
// the document true.
TEST(StreamProtocol, ExampleFrameBytes) {
  v1::Frame f;
  f.set_version(io::kStreamProtocolVersion);
  f.set_subject("alice");
  f.set_skeleton_id(0x0123456789abcdefull);
  f.set_frame_number(42);
  f.set_capture_time_us(1700000000000000);
  f.add_channels(1.5f);
  f.add_channels(-90.0f);
  f.add_channels(0.25f);
  std::string payload;
  ASSERT_TRUE(io::serialize_into(f, payload));
  const std::string topic = io::frame_topic("alice");
  std::printf("part 1 (topic, %zu bytes):\n%s\npart 2 (payload, %zu bytes):\n%s\n", topic.size(),
              hex(topic).c_str(), payload.size(), hex(payload).c_str());
  EXPECT_EQ(hex(topic), "66 72 61 6d 65 2f 61 6c 69 63 65");
  EXPECT_EQ(hex(payload),
            "08 01 12 05 61 6c 69 63 65 19 ef cd ab 89 67 45\n"
            "23 01 20 2a 28 80 80 f9 c0 c1 c4 82 03 3a 0c 00\n"
            "00 c0 3f 00 00 b4 c2 00 00 80 3e");
}

// ---------------------------------------------------------------------------
// The daemon on loopback.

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

class DaemonTest : public ::testing::Test {
 protected:
  void start(const std::function<void(daemon::DaemonConfig&)>& tweak = {}) {
    model_path_ = write_library("daemon");
    source_.set(zmq::sockopt::linger, 0);
    source_.bind("tcp://127.0.0.1:*");
    daemon::DaemonConfig c;
    c.model_path = model_path_;
    c.sub_endpoints = {source_.get(zmq::sockopt::last_endpoint)};
    c.pub_endpoint = "tcp://127.0.0.1:*";
    c.control_endpoint = "tcp://127.0.0.1:*";
    if (tweak) tweak(c);
    daemon_ = std::make_unique<daemon::Daemon>(c);
    thread_ = std::thread([this] {
      t_count_allocations = true;
      daemon_->run(stop_);
    });
    sink_.set(zmq::sockopt::linger, 0);
    sink_.set(zmq::sockopt::subscribe, "");
    sink_.connect(daemon_->pub_endpoint());
    control_.set(zmq::sockopt::linger, 0);
    control_.connect(daemon_->control_endpoint());
  }

  void TearDown() override {
    if (!thread_.joinable()) return;
    const auto t0 = Clock::now();
    stop_ = 1;
    thread_.join();
    EXPECT_LT(Clock::now() - t0, 1s) << "run() must return within a second of the stop flag";
  }

  v1::SkeletonUpdate skeleton_update(const std::string& subject, const Skeleton& s) {
    v1::SkeletonUpdate u;
    u.set_version(io::kStreamProtocolVersion);
    u.set_subject(subject);
    io::skeleton_to_proto(s, u.mutable_skeleton());
    u.set_nominal_frame_rate_hz(30);
    return u;
  }

  void send(const std::string& topic, const std::string& payload) {
    ASSERT_TRUE(io::send_envelope(source_, topic, payload));
  }

  // Announces `subject` until its skeleton comes back out of the daemon: both
  // connections are then up (the slow-joiner handshake).
  void announce(const std::string& subject, const Skeleton& s = test_skeleton()) {
    const std::string payload = skeleton_update(subject, s).SerializeAsString();
    const auto deadline = Clock::now() + 5s;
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

  v1::Frame frame(const std::string& subject, std::uint64_t number, std::int64_t time_us,
                  std::vector<float> values = {}) {
    v1::Frame f;
    f.set_version(io::kStreamProtocolVersion);
    f.set_subject(subject);
    f.set_skeleton_id(test_skeleton().layout_id());
    f.set_frame_number(number);
    f.set_capture_time_us(time_us);
    if (values.empty()) {
      for (int c = 0; c < test_skeleton().channel_count(); ++c)
        values.push_back(static_cast<float>(number % 17) + 0.5f * static_cast<float>(c));
    }
    for (float v : values) f.add_channels(v);
    return f;
  }

  void send_frame(const v1::Frame& f) { send(io::frame_topic(f.subject()), f.SerializeAsString()); }

  // The next frame of `subject` out of the daemon (skipping other messages).
  v1::Frame next_frame(const std::string& subject, std::chrono::milliseconds timeout = 3s) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      auto m = receive(sink_, 50ms);
      if (!m || m->topic != io::frame_topic(subject)) continue;
      v1::Frame f;
      EXPECT_TRUE(f.ParseFromString(m->payload));
      return f;
    }
    ADD_FAILURE() << "no frame of " << subject << " came out";
    return v1::Frame{};
  }

  v1::ControlReply request(const v1::ControlRequest& req) {
    return test::control_request(control_, req, 3s);
  }

  v1::Stats stats() {
    v1::ControlRequest req;
    req.mutable_stats();
    return request(req).stats();
  }

  static std::uint64_t count(const google::protobuf::RepeatedPtrField<v1::ReasonCount>& list,
                             const std::string& reason) {
    for (const auto& rc : list)
      if (rc.reason() == reason) return rc.count();
    return 0;
  }

  // A good frame of alice that must come out: proves the daemon is up and
  // everything sent before it has been handled.
  void expect_alive(std::uint64_t number) {
    send_frame(frame("alice", number, 1000000 + static_cast<std::int64_t>(number) * 33333));
    const v1::Frame out = next_frame("alice");
    EXPECT_EQ(out.frame_number(), number);
    EXPECT_NE(out.pass_reason(), v1::PASS_REASON_UNKNOWN_SKELETON);
  }

  zmq::context_t context_{1};
  zmq::socket_t source_{context_, zmq::socket_type::pub};
  zmq::socket_t sink_{context_, zmq::socket_type::sub};
  zmq::socket_t control_{context_, zmq::socket_type::req};
  std::string model_path_;
  std::unique_ptr<daemon::Daemon> daemon_;
  volatile std::sig_atomic_t stop_ = 0;
  std::thread thread_;
};

TEST_F(DaemonTest, TwoSubjectsEachFrameInGivesOneOut) {
  start();
  announce("alice");
  announce("bob");
  const int n = 60;
  for (int i = 0; i < n; ++i) {
    v1::Frame a = frame("alice", 100 + static_cast<std::uint64_t>(i), 1000000 + i * 33333);
    a.set_timecode("10:02:13:07");
    a.set_timecode_rate(30);
    send_frame(a);
    send_frame(frame("bob", 7 + static_cast<std::uint64_t>(i), 5000000 + i * 33333));
  }
  std::vector<std::uint64_t> alice, bob;
  const auto deadline = Clock::now() + 5s;
  while ((alice.size() < n || bob.size() < n) && Clock::now() < deadline) {
    auto m = receive(sink_, 50ms);
    if (!m || m->topic.rfind("frame/", 0) != 0) continue;
    v1::Frame f;
    ASSERT_TRUE(f.ParseFromString(m->payload));
    EXPECT_EQ(f.channels_size(), test_skeleton().channel_count());
    EXPECT_NE(f.status(), v1::FRAME_STATUS_UNSPECIFIED);
    (m->topic == "frame/alice" ? alice : bob).push_back(f.frame_number());
    if (m->topic == "frame/alice") {
      EXPECT_EQ(f.timecode(), "10:02:13:07");
      EXPECT_EQ(f.timecode_rate(), 30u);
    }
    EXPECT_EQ(f.subject(), m->topic.substr(6));
  }
  ASSERT_EQ(alice.size(), static_cast<std::size_t>(n));
  ASSERT_EQ(bob.size(), static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(alice[static_cast<std::size_t>(i)], 100u + static_cast<unsigned>(i));
    EXPECT_EQ(bob[static_cast<std::size_t>(i)], 7u + static_cast<unsigned>(i));
  }
  const v1::Stats st = stats();
  EXPECT_EQ(st.frames_in(), 2u * n);
  EXPECT_EQ(st.frames_out(), 2u * n);
  EXPECT_EQ(st.frames_dropped(), 0u);
  EXPECT_EQ(st.processing().count(), 2u * n);
  EXPECT_LE(st.processing().p50_us(), st.processing().p999_us());
}

// Restyled frames leave in batches (daemon.cpp, kSendBatch); a skeleton
// announcement published in the middle of a batch must still come out after
// the frames that came in before it and before the ones after it.
TEST_F(DaemonTest, ASkeletonChangeInsideABurstKeepsItsPlaceAmongTheFrames) {
  start();
  announce("alice");
  Skeleton changed = test_skeleton();
  changed.joints[2].end_site = {0, 7, 0};  // new bytes: the daemon announces it again
  const std::string update = skeleton_update("alice", changed).SerializeAsString();
  const std::uint64_t n = 40;  // frames on either side, more than one send batch
  for (int round = 0; round < 3; ++round) {
    const std::uint64_t base = 1000 * static_cast<std::uint64_t>(round + 1);
    const auto time_of = [&](std::uint64_t k) {
      return 1000000 + static_cast<std::int64_t>(base + k) * 33333;
    };
    for (std::uint64_t k = 0; k < n; ++k) send_frame(frame("alice", base + k, time_of(k)));
    // Alternately the changed skeleton and the original one: each is new.
    send(io::skeleton_topic("alice"),
         round % 2 == 0 ? update : skeleton_update("alice", test_skeleton()).SerializeAsString());
    for (std::uint64_t k = n; k < 2 * n; ++k) send_frame(frame("alice", base + k, time_of(k)));

    // What came out, in order: frame numbers, and -1 for the new skeleton.
    const double expected_y = round % 2 == 0 ? 7 : 5;
    std::vector<std::int64_t> seen;
    std::size_t frames = 0;
    const auto deadline = Clock::now() + 5s;
    while (frames < 2 * n && Clock::now() < deadline) {
      auto m = receive(sink_, 50ms);
      if (!m) continue;
      if (m->topic == io::frame_topic("alice")) {
        v1::Frame f;
        ASSERT_TRUE(f.ParseFromString(m->payload));
        seen.push_back(static_cast<std::int64_t>(f.frame_number() - base));
        ++frames;
      } else if (m->topic == io::skeleton_topic("alice")) {
        v1::SkeletonUpdate u;
        ASSERT_TRUE(u.ParseFromString(m->payload));
        const Skeleton got = io::skeleton_from_proto(u.skeleton());
        // The once-a-second repeat of the old skeleton may come anywhere.
        if (got.joints.size() == 3 && got.joints[2].end_site.y() == expected_y) seen.push_back(-1);
      }
    }
    ASSERT_EQ(frames, 2 * n) << "round " << round;
    std::vector<std::int64_t> want;
    for (std::uint64_t k = 0; k < 2 * n; ++k) {
      if (k == n) want.push_back(-1);
      want.push_back(static_cast<std::int64_t>(k));
    }
    // Only the first sight of the new skeleton counts (a repeat may follow).
    const auto first = std::find(seen.begin(), seen.end(), -1);
    ASSERT_NE(first, seen.end()) << "round " << round << ": the new skeleton never came out";
    seen.erase(std::remove(first + 1, seen.end(), -1), seen.end());
    EXPECT_EQ(seen, want) << "round " << round;
  }
}

// The periodic repeat of every skeleton is spread over its period: with 30
// subjects and a 0.3 s repeat, about 10 come out every 100 ms, never the
// whole set in one burst (it was, before; a thousand subjects made that a
// megabyte in front of the frames behind it).
TEST_F(DaemonTest, SkeletonRepeatsAreSpreadOverThePeriod) {
  start([](daemon::DaemonConfig& c) { c.skeleton_repeat_s = 0.3; });
  const int n = 30;
  for (int k = 0; k < n; ++k) announce("s" + std::to_string(k));
  while (receive(sink_, 100ms)) {
  }
  std::map<std::string, int> per_subject;
  std::map<long, int> per_slot;  // 50 ms slots
  const auto t0 = Clock::now();
  while (Clock::now() - t0 < 900ms) {
    auto m = receive(sink_, 20ms);
    if (!m || m->topic.rfind("skeleton/", 0) != 0) continue;
    ++per_subject[m->topic];
    ++per_slot[static_cast<long>((Clock::now() - t0) / 50ms)];
  }
  ASSERT_EQ(per_subject.size(), static_cast<std::size_t>(n)) << "every subject repeated";
  int fewest = 1 << 30, most = 0, busiest = 0;
  for (const auto& [topic, count] : per_subject)
    fewest = std::min(fewest, count), most = std::max(most, count);
  for (const auto& [slot, count] : per_slot) busiest = std::max(busiest, count);
  std::printf("[ repeat  ] each subject %d to %d times in 0.9 s; at most %d in one 50 ms slot\n",
              fewest, most, busiest);
  EXPECT_GE(fewest, 2);
  EXPECT_LE(most, 4);
  EXPECT_LE(busiest, n / 2);
}

TEST_F(DaemonTest, FramePathAllocatesNothingOnceWarm) {
  start();
  announce("alice");
  std::vector<std::string> payloads;
  for (std::uint64_t i = 0; i < 1200; ++i) {
    v1::Frame f = frame("alice", i, 1000000 + static_cast<std::int64_t>(i) * 33333);
    f.set_timecode("10:02:13:07");
    payloads.push_back(f.SerializeAsString());
  }
  const auto pump = [&](std::size_t from, std::size_t to) {
    for (std::size_t i = from; i < to; ++i) {
      send(io::frame_topic("alice"), payloads[i]);
      ASSERT_EQ(next_frame("alice").frame_number(), i);
    }
  };
  pump(0, 200);  // warm-up: buffers grow to their final size
  const std::uint64_t before = g_allocations.load();
  ASSERT_GT(before, 0u) << "the counter must have seen the warm-up allocate";
  pump(200, payloads.size());
  EXPECT_EQ(g_allocations.load() - before, 0u)
      << "C++ allocations on the daemon thread over 1000 frames";
}

TEST_F(DaemonTest, LateSubscriberGetsTheSkeleton) {
  start();
  announce("alice");
  zmq::socket_t late(context_, zmq::socket_type::sub);
  late.set(zmq::sockopt::linger, 0);
  late.set(zmq::sockopt::subscribe, "skeleton/alice");
  late.connect(daemon_->pub_endpoint());
  auto m = receive(late, 3s);
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(m->topic, "skeleton/alice");
  v1::SkeletonUpdate u;
  ASSERT_TRUE(u.ParseFromString(m->payload));
  EXPECT_EQ(u.subject(), "alice");
  EXPECT_EQ(u.version(), io::kStreamProtocolVersion);
  EXPECT_EQ(u.skeleton().layout_id(), test_skeleton().layout_id());
  EXPECT_EQ(u.nominal_frame_rate_hz(), 30);
}

TEST_F(DaemonTest, EndOfStreamIsPassedOn) {
  start();
  announce("alice");
  v1::EndOfStream e;
  e.set_subject("alice");
  e.set_last_frame_number(99);
  send(io::eos_topic("alice"), e.SerializeAsString());
  const auto deadline = Clock::now() + 3s;
  while (Clock::now() < deadline) {
    auto m = receive(sink_, 50ms);
    if (!m || m->topic != "eos/alice") continue;
    v1::EndOfStream back;
    ASSERT_TRUE(back.ParseFromString(m->payload));
    EXPECT_EQ(back.last_frame_number(), 99u);
    EXPECT_EQ(back.version(), io::kStreamProtocolVersion);
    return;
  }
  FAIL() << "eos/alice was not passed on";
}

TEST_F(DaemonTest, FramesOfAnUnannouncedSkeletonPassThroughUnchanged) {
  start();
  announce("alice");
  const v1::Frame in = frame("carol", 5, 1000000);
  send_frame(in);
  const v1::Frame out = next_frame("carol");
  EXPECT_EQ(out.frame_number(), 5u);
  EXPECT_EQ(out.status(), v1::FRAME_STATUS_PASS_THROUGH);
  EXPECT_EQ(out.pass_reason(), v1::PASS_REASON_UNKNOWN_SKELETON);
  ASSERT_EQ(out.channels_size(), in.channels_size());
  for (int c = 0; c < in.channels_size(); ++c) EXPECT_EQ(out.channels(c), in.channels(c));
  expect_alive(1);
  EXPECT_EQ(count(stats().passed_through(), "unknown_skeleton"), 1u);
}

TEST_F(DaemonTest, UndecodablePayloadIsDroppedAndCounted) {
  start();
  announce("alice");
  send(io::frame_topic("alice"), std::string("\xff\xff\xff\xff\xff", 5));
  expect_alive(1);
  const v1::Stats st = stats();
  EXPECT_EQ(count(st.dropped(), "undecodable_frame"), 1u);
  EXPECT_EQ(st.frames_dropped(), 1u);
  EXPECT_EQ(st.frames_in(), st.frames_out() + st.frames_dropped());
}

TEST_F(DaemonTest, ChannelCountDisagreeingWithTheSkeletonPassesThrough) {
  start();
  announce("alice");
  send_frame(frame("alice", 1, 1000000, {1, 2, 3, 4, 5}));
  const v1::Frame out = next_frame("alice");
  EXPECT_EQ(out.pass_reason(), v1::PASS_REASON_CHANNEL_COUNT);
  ASSERT_EQ(out.channels_size(), 5);
  EXPECT_EQ(out.channels(4), 5.0f);
  expect_alive(2);
  EXPECT_EQ(count(stats().passed_through(), "channel_count"), 1u);
}

// Output frames are built in fixed 1 KB send buffers; one that does not fit
// (300 channels here, passed through for their count) gets a message of its
// own, whole, and the stats say how many went which way.
TEST_F(DaemonTest, AFrameOverASendBufferGetsAMessageOfItsOwnAndIsCounted) {
  start();
  announce("alice");
  expect_alive(1);
  std::vector<float> wide(300);
  for (std::size_t c = 0; c < wide.size(); ++c) wide[c] = 0.25f * static_cast<float>(c);
  send_frame(frame("alice", 2, 1066666, wide));
  const v1::Frame out = next_frame("alice");
  EXPECT_EQ(out.pass_reason(), v1::PASS_REASON_CHANNEL_COUNT);
  ASSERT_EQ(out.channels_size(), 300);
  for (int c = 0; c < 300; ++c) ASSERT_EQ(out.channels(c), 0.25f * static_cast<float>(c)) << c;
  expect_alive(3);
  const v1::Stats st = stats();
  EXPECT_EQ(st.frames_out(), 3u);
  EXPECT_EQ(st.frames_sent_own_message(), 1u);
  EXPECT_EQ(st.frames_sent_from_buffers(), 2u);
  EXPECT_LE(st.send_buffers_held(), 2u);
}

// A frame the filter refuses (bad values, time going back) reports the last
// good frame's action and phase, as it leaves the filter's state alone.
TEST_F(DaemonTest, ARefusedFrameKeepsTheLastGoodActionAndPhase) {
  start();
  announce("alice");
  expect_alive(1);  // frame 1 at 1,033,333 us
  send_frame(frame("alice", 2, 1066666));
  const v1::Frame good = next_frame("alice");
  ASSERT_NE(good.pass_reason(), v1::PASS_REASON_BAD_VALUES);
  ASSERT_LE(good.pass_reason(), v1::PASS_REASON_NO_STYLE) << "the filter ran";
  ASSERT_FALSE(good.action().empty()) << "the filter names its best action from the start";
  v1::Frame bad = frame("alice", 3, 1099999);
  bad.set_channels(7, std::numeric_limits<float>::quiet_NaN());
  send_frame(bad);
  const v1::Frame after_bad = next_frame("alice");
  EXPECT_EQ(after_bad.pass_reason(), v1::PASS_REASON_BAD_VALUES);
  EXPECT_EQ(after_bad.action(), good.action());
  EXPECT_EQ(after_bad.phase(), good.phase());
  send_frame(frame("alice", 4, 1050000));  // before the good frame's capture time
  const v1::Frame back = next_frame("alice");
  EXPECT_EQ(back.pass_reason(), v1::PASS_REASON_TIME_BACKWARDS);
  EXPECT_EQ(back.action(), good.action());
  EXPECT_EQ(back.phase(), good.phase());
}

TEST_F(DaemonTest, NonFiniteValuesPassThroughAndDoNotPoisonTheFilter) {
  start();
  announce("alice");
  expect_alive(1);
  v1::Frame bad = frame("alice", 2, 2000000);
  bad.set_channels(7, std::numeric_limits<float>::quiet_NaN());
  bad.set_channels(8, std::numeric_limits<float>::infinity());
  send_frame(bad);
  const v1::Frame out = next_frame("alice");
  EXPECT_EQ(out.pass_reason(), v1::PASS_REASON_BAD_VALUES);
  EXPECT_TRUE(std::isnan(out.channels(7)));
  EXPECT_TRUE(std::isinf(out.channels(8)));
  send_frame(frame("alice", 3, 3000000));
  const v1::Frame next = next_frame("alice");
  EXPECT_NE(next.pass_reason(), v1::PASS_REASON_BAD_VALUES);
  for (float v : next.channels()) EXPECT_TRUE(std::isfinite(v));
  EXPECT_EQ(count(stats().passed_through(), "bad_values"), 1u);
}

TEST_F(DaemonTest, FrameNumbersBackwardsOrRepeatedPassThrough) {
  start();
  announce("alice");
  send_frame(frame("alice", 10, 1000000));
  send_frame(frame("alice", 11, 1033333));
  send_frame(frame("alice", 11, 1066666));
  send_frame(frame("alice", 9, 1099999));
  EXPECT_NE(next_frame("alice").pass_reason(), v1::PASS_REASON_FRAME_NUMBER);
  EXPECT_NE(next_frame("alice").pass_reason(), v1::PASS_REASON_FRAME_NUMBER);
  const v1::Frame repeated = next_frame("alice");
  EXPECT_EQ(repeated.frame_number(), 11u);
  EXPECT_EQ(repeated.pass_reason(), v1::PASS_REASON_FRAME_NUMBER);
  const v1::Frame backwards = next_frame("alice");
  EXPECT_EQ(backwards.frame_number(), 9u);
  EXPECT_EQ(backwards.pass_reason(), v1::PASS_REASON_FRAME_NUMBER);
  expect_alive(12);
  EXPECT_EQ(count(stats().passed_through(), "frame_number"), 2u);
}

TEST_F(DaemonTest, TimestampsBackwardsPassThrough) {
  start();
  announce("alice");
  send_frame(frame("alice", 1, 2000000));
  send_frame(frame("alice", 2, 1000000));
  send_frame(frame("alice", 3, 2000000));
  EXPECT_NE(next_frame("alice").pass_reason(), v1::PASS_REASON_TIME_BACKWARDS);
  EXPECT_EQ(next_frame("alice").pass_reason(), v1::PASS_REASON_TIME_BACKWARDS);
  EXPECT_EQ(next_frame("alice").pass_reason(), v1::PASS_REASON_TIME_BACKWARDS);
  send_frame(frame("alice", 4, 2100000));
  EXPECT_NE(next_frame("alice").pass_reason(), v1::PASS_REASON_TIME_BACKWARDS);
  EXPECT_EQ(count(stats().passed_through(), "time_backwards"), 2u);
}

TEST_F(DaemonTest, OversizedMessageIsCountedAndTheInputReconnects) {
  start([](daemon::DaemonConfig& c) { c.max_message_bytes = 4096; });
  announce("alice");
  send_frame(frame("alice", 1, 1000000, std::vector<float>(4000, 1.0f)));
  // libzmq drops the connection; the daemon reconnects. Keep sending good
  // frames until one comes out again.
  bool back = false;
  for (std::uint64_t n = 2; n < 200 && !back; ++n) {
    send_frame(frame("alice", n, 1000000 + static_cast<std::int64_t>(n) * 33333));
    const auto until = Clock::now() + 50ms;
    while (Clock::now() < until && !back) {
      auto m = receive(sink_, 10ms);
      back = m && m->topic == "frame/alice";
    }
  }
  ASSERT_TRUE(back) << "the input never came back after the oversized message";
  EXPECT_GE(count(stats().dropped(), "oversized"), 1u);
}

// A source that goes away and comes back (a player that ended, a restart)
// drops nothing: libzmq reconnects by itself, and the daemon no longer
// counts the disconnect as an oversized message. With a host name, libzmq's
// events name the input by its resolved address after the first reconnect.
class SourceRestart : public DaemonTest, public ::testing::WithParamInterface<const char*> {};

TEST_P(SourceRestart, IsNotCountedOversized) {
  const std::string host = GetParam();
  start([&](daemon::DaemonConfig& c) {
    const std::string ep = c.sub_endpoints.front();  // tcp://127.0.0.1:PORT
    c.sub_endpoints = {"tcp://" + host + ep.substr(ep.rfind(':'))};
  });
  announce("alice");
  const std::string endpoint = source_.get(zmq::sockopt::last_endpoint);
  std::uint64_t n = 0;
  for (int round = 0; round < 3; ++round) {
    source_.close();
    source_ = zmq::socket_t(context_, zmq::socket_type::pub);
    source_.set(zmq::sockopt::linger, 0);
    // libzmq lets the old listener go on its I/O thread, a moment later.
    const auto deadline = Clock::now() + 5s;
    for (bool bound = false; !bound;) {
      try {
        source_.bind(endpoint);
        bound = true;
      } catch (const zmq::error_t& e) {
        ASSERT_EQ(e.num(), EADDRINUSE) << e.what();
        ASSERT_LT(Clock::now(), deadline) << "cannot bind " << endpoint << " again";
        std::this_thread::sleep_for(10ms);
      }
    }
    // Frames until one comes out: the daemon's input is back.
    bool back = false;
    while (!back && Clock::now() < deadline + 5s) {
      send_frame(frame("alice", ++n, 1000000 + static_cast<std::int64_t>(n) * 33333));
      const auto until = Clock::now() + 50ms;
      while (Clock::now() < until && !back) {
        auto m = receive(sink_, 10ms);
        back = m && m->topic == "frame/alice";
      }
    }
    ASSERT_TRUE(back) << "round " << round << ": the input never came back";
  }
  std::this_thread::sleep_for(300ms);  // past the daemon's wait for libzmq's reconnect
  EXPECT_EQ(count(stats().dropped(), "oversized"), 0u);
}

INSTANTIATE_TEST_SUITE_P(ByAddressAndByName, SourceRestart,
                         ::testing::Values("127.0.0.1", "localhost"));

TEST_F(DaemonTest, SkeletonThatDoesNotFitTheModelPassesThroughAndIsReported) {
  start();
  announce("alice");
  Skeleton other = test_skeleton();
  other.joints.push_back(joint("Tail", 0, {Channel::kXrotation}, 12));
  announce("dave", other);
  v1::Frame in = frame("dave", 1, 1000000, std::vector<float>(13, 2.0f));
  in.set_skeleton_id(other.layout_id());
  send_frame(in);
  const v1::Frame out = next_frame("dave");
  EXPECT_EQ(out.pass_reason(), v1::PASS_REASON_SKELETON_MISMATCH);
  EXPECT_EQ(out.channels(12), 2.0f);
  expect_alive(1);
  v1::ControlRequest req;
  req.mutable_list();
  const v1::ControlReply reply = request(req);
  bool seen = false;
  for (const auto& s : reply.subjects()) {
    if (s.subject() != "dave") continue;
    seen = true;
    EXPECT_FALSE(s.skeleton_matches());
    EXPECT_NE(s.mismatch().find("subject dave"), std::string::npos) << s.mismatch();
  }
  EXPECT_TRUE(seen);
}

TEST_F(DaemonTest, InvalidSkeletonIsRejectedAndItsFramesPassThrough) {
  start();
  announce("alice");
  v1::SkeletonUpdate u = skeleton_update("erin", test_skeleton());
  u.mutable_skeleton()->mutable_joints(2)->set_parent(7);
  u.mutable_skeleton()->set_layout_id(0);
  send(io::skeleton_topic("erin"), u.SerializeAsString());
  send_frame(frame("erin", 1, 1000000));
  EXPECT_EQ(next_frame("erin").pass_reason(), v1::PASS_REASON_UNKNOWN_SKELETON);
  EXPECT_EQ(stats().skeletons_rejected(), 1u);
}

TEST_F(DaemonTest, ControlSetStyleListAndStats) {
  start();
  announce("alice");
  expect_alive(1);
  v1::ControlRequest req;
  req.mutable_set_style()->set_subject("alice");
  req.mutable_set_style()->set_style("sprightly");
  v1::ControlReply reply = request(req);
  EXPECT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("unknown style 'sprightly'"), std::string::npos) << reply.error();
  EXPECT_NE(reply.error().find("elderly"), std::string::npos) << reply.error();

  req.mutable_set_style()->set_subject("zed");
  req.mutable_set_style()->set_style("elderly");
  reply = request(req);
  EXPECT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("unknown subject 'zed'"), std::string::npos) << reply.error();

  req.mutable_set_style()->set_subject("alice");
  req.mutable_set_style()->set_weight(0.5f);
  req.mutable_set_style()->set_ramp_s(0.2f);
  reply = request(req);
  EXPECT_TRUE(reply.ok()) << reply.error();

  v1::ControlRequest list;
  list.mutable_list();
  reply = request(list);
  ASSERT_TRUE(reply.ok());
  ASSERT_EQ(reply.styles_size(), 1);
  EXPECT_EQ(reply.styles(0), "elderly");
  ASSERT_EQ(reply.actions_size(), 1);
  EXPECT_EQ(reply.actions(0), "walk");
  ASSERT_EQ(reply.subjects_size(), 1);
  EXPECT_EQ(reply.subjects(0).subject(), "alice");
  EXPECT_EQ(reply.subjects(0).style(), "elderly");
  EXPECT_FLOAT_EQ(reply.subjects(0).target_weight(), 0.5f);
  EXPECT_TRUE(reply.subjects(0).skeleton_matches());

  send_frame(frame("alice", 2, 2000000));
  EXPECT_EQ(next_frame("alice").style(), "elderly");

  v1::ControlRequest bypass;
  bypass.mutable_set_bypass()->set_all_subjects(true);
  bypass.mutable_set_bypass()->set_on(true);
  EXPECT_TRUE(request(bypass).ok());

  const v1::Stats st = stats();
  EXPECT_EQ(st.frames_in(), 2u);
  EXPECT_EQ(st.frames_out(), 2u);
  EXPECT_EQ(st.frames_restyled() + st.frames_passed_through(), 2u);
  EXPECT_GE(st.skeletons_in(), 1u);
  EXPECT_EQ(st.control_errors(), 2u);
  EXPECT_EQ(st.control_requests(), 6u);  // 3 set_style, list, set_bypass, this one

  v1::ControlRequest empty;
  EXPECT_FALSE(request(empty).ok());
  zmq::message_t junk(std::string("\xff\xff", 2));
  control_.send(junk, zmq::send_flags::none);
  zmq::pollitem_t item{control_.handle(), 0, ZMQ_POLLIN, 0};
  ASSERT_EQ(zmq::poll(&item, 1, 3s), 1);
  zmq::message_t m;
  (void)control_.recv(m);
  v1::ControlReply junk_reply;
  ASSERT_TRUE(junk_reply.ParseFromArray(m.data(), static_cast<int>(m.size())));
  EXPECT_FALSE(junk_reply.ok());
}

// While frames keep coming, the daemon polls its input and output only and
// gives the control socket a turn every few milliseconds (Daemon::Impl::run):
// a request sent into a steady stream is answered while the stream goes on,
// and the frames on either side of it are all handled. A daemon that never
// polled control while input flows fails it (unless the sender stalls for
// more than 5 ms, which would give that daemon an idle poll).
TEST_F(DaemonTest, ControlIsAnsweredWhileFramesKeepComing) {
  start();
  announce("alice");
  expect_alive(1);
  std::uint64_t number = 2;
  const auto send_next = [&] {
    send_frame(frame("alice", number, 1000000 + static_cast<std::int64_t>(number) * 33333));
    ++number;
    std::this_thread::sleep_for(200us);
  };
  for (int i = 0; i < 40; ++i) send_next();  // the stream is flowing
  v1::ControlRequest req;
  req.mutable_stats();
  test::send_control_request(control_, req);
  zmq::pollitem_t item{control_.handle(), 0, ZMQ_POLLIN, 0};
  const auto sent = Clock::now();
  bool answered = false;
  while (!answered && Clock::now() - sent < 2s) {
    send_next();
    answered = zmq::poll(&item, 1, 0ms) == 1;
  }
  ASSERT_TRUE(answered) << "no reply within 2 s while a frame came every 0.2 ms (" << number
                        << " sent)";
  const v1::ControlReply reply = test::read_control_reply(control_);
  ASSERT_TRUE(reply.ok()) << reply.error();
  for (int i = 0; i < 40; ++i) send_next();
  const std::uint64_t last = number - 1;
  std::vector<std::uint64_t> out;  // every frame out after expect_alive's
  const auto deadline = Clock::now() + 5s;
  while ((out.empty() || out.back() != last) && Clock::now() < deadline) {
    auto got = receive(sink_, 50ms);
    if (!got || got->topic != io::frame_topic("alice")) continue;
    v1::Frame f;
    ASSERT_TRUE(f.ParseFromString(got->payload));
    out.push_back(f.frame_number());
  }
  ASSERT_EQ(out.size(), last - 1);
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i], i + 2);
}

// A client may keep several requests in flight on one connection (a DEALER,
// PROTOCOL.md section 1) or ask again the moment its reply comes (a REQ in a
// loop). libzmq's REP drops a reply without an error when the connection
// looks full, and a socket that answered request after request without
// reading its commands judged a free connection full (io::recv_request). Each of
// 2,000 requests here, 7 in flight at a time (the most PROTOCOL.md section 5
// promises), must be answered, in order.
TEST_F(DaemonTest, EveryControlRequestIsAnsweredWithSeveralInFlight) {
  start();
  zmq::socket_t dealer{context_, zmq::socket_type::dealer};
  dealer.set(zmq::sockopt::linger, 0);
  dealer.connect(daemon_->control_endpoint());
  v1::ControlRequest req;
  req.mutable_stats();
  const std::string bytes = req.SerializeAsString();
  const auto ask = [&] {
    dealer.send(zmq::message_t(), zmq::send_flags::sndmore);  // REQ's empty delimiter
    dealer.send(zmq::buffer(bytes), zmq::send_flags::none);
  };
  constexpr int kRequests = 2000, kInFlight = 7;
  int sent = 0, answered = 0;
  std::uint64_t first = 0;
  for (; sent < kInFlight; ++sent) ask();
  zmq::pollitem_t item{dealer.handle(), 0, ZMQ_POLLIN, 0};
  while (answered < kRequests) {
    ASSERT_EQ(zmq::poll(&item, 1, 3s), 1)
        << "reply " << answered + 1 << " of " << kRequests << " never came";
    zmq::message_t delimiter, body;
    ASSERT_TRUE(dealer.recv(delimiter));
    ASSERT_EQ(delimiter.size(), 0u);
    ASSERT_TRUE(delimiter.more());
    ASSERT_TRUE(dealer.recv(body));
    v1::ControlReply reply;
    ASSERT_TRUE(reply.ParseFromArray(body.data(), static_cast<int>(body.size())));
    ASSERT_TRUE(reply.ok()) << reply.error();
    // The daemon counts the request it answers: consecutive, none skipped.
    if (answered == 0) first = reply.stats().control_requests();
    ASSERT_EQ(reply.stats().control_requests(), first + static_cast<std::uint64_t>(answered));
    ++answered;
    if (sent < kRequests) {
      ask();
      ++sent;
    }
  }
  EXPECT_EQ(stats().control_requests(), first + kRequests);
}

TEST_F(DaemonTest, ReloadOfACorruptFileKeepsServing) {
  start();
  announce("alice");
  const std::string dir = test::temp_dir("daemon-reload");
  const std::string corrupt = dir + "/corrupt.rslib";
  std::string bytes = io::encode_library(test_library(), corrupt);
  write_bytes(corrupt, bytes.substr(0, bytes.size() / 2));  // truncated
  v1::ControlRequest req;
  req.mutable_reload()->set_path(corrupt);
  v1::ControlReply reply = request(req);
  EXPECT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("still serving " + model_path_), std::string::npos) << reply.error();
  EXPECT_NE(reply.error().find(corrupt), std::string::npos) << reply.error();
  EXPECT_EQ(reply.model_path(), model_path_);
  expect_alive(1);

  req.mutable_reload()->set_path(dir + "/missing.rslib");
  EXPECT_FALSE(request(req).ok());

  const std::string good = dir + "/good.rslib";
  io::save_library(good, test_library());
  req.mutable_reload()->set_path(good);
  reply = request(req);
  EXPECT_TRUE(reply.ok()) << reply.error();
  EXPECT_EQ(reply.model_path(), good);
  expect_alive(2);
  const v1::Stats st = stats();
  EXPECT_EQ(st.reloads(), 1u);
  EXPECT_EQ(st.reload_failures(), 2u);
}

TEST_F(DaemonTest, IdleSubjectsAreForgotten) {
  start([](daemon::DaemonConfig& c) { c.subject_timeout_s = 0.3; });
  announce("alice");
  const auto deadline = Clock::now() + 5s;
  std::uint64_t forgotten = 0;
  while (forgotten == 0 && Clock::now() < deadline) {
    (void)receive(sink_, 100ms);  // the pause between looks
    forgotten = stats().subjects_forgotten();
  }
  EXPECT_EQ(forgotten, 1u);
  v1::ControlRequest list;
  list.mutable_list();
  EXPECT_EQ(request(list).subjects_size(), 0);
}

TEST_F(DaemonTest, SubjectLimitEvictsTheLongestIdle) {
  start([](daemon::DaemonConfig& c) { c.max_subjects = 2; });
  announce("alice");
  for (const char* s : {"bob", "carol"}) {
    send_frame(frame(s, 1, 1000000));
    next_frame(s);
  }
  const v1::Stats st = stats();
  EXPECT_EQ(st.subjects_evicted(), 1u);
  v1::ControlRequest list;
  list.mutable_list();
  const v1::ControlReply reply = request(list);
  ASSERT_EQ(reply.subjects_size(), 2);
  for (const auto& s : reply.subjects()) EXPECT_NE(s.subject(), "alice");
}

TEST(DaemonStartup, RefusesABadModelFileClearly) {
  const std::string dir = test::temp_dir("daemon-startup");
  daemon::DaemonConfig c;
  c.sub_endpoints = {"tcp://127.0.0.1:1"};
  c.pub_endpoint = "tcp://127.0.0.1:*";
  c.control_endpoint = "tcp://127.0.0.1:*";
  c.model_path = dir + "/missing.rslib";
  EXPECT_THROW(daemon::Daemon{c}, io::FileError);
  c.model_path = dir + "/truncated.rslib";
  const std::string bytes = io::encode_library(test_library(), c.model_path);
  write_bytes(c.model_path, bytes.substr(0, 30));
  EXPECT_THROW(daemon::Daemon{c}, io::FileError);
  c.model_path = dir + "/newer.rslib";
  std::string newer = bytes;
  newer[8] = 99;  // the version field follows the 8-byte magic
  write_bytes(c.model_path, newer);
  try {
    daemon::Daemon d{c};
    ADD_FAILURE() << "a newer format version was accepted";
  } catch (const io::FileError& e) {
    EXPECT_NE(std::string(e.what()).find(c.model_path), std::string::npos) << e.what();
  }
}

TEST(DaemonStartup, RefusesANonLoopbackControlEndpoint) {
  EXPECT_TRUE(daemon::is_loopback_endpoint("tcp://127.0.0.1:5571"));
  EXPECT_TRUE(daemon::is_loopback_endpoint("tcp://localhost:5571"));
  EXPECT_TRUE(daemon::is_loopback_endpoint("tcp://[::1]:5571"));
  EXPECT_TRUE(daemon::is_loopback_endpoint("ipc:///tmp/restyled"));
  EXPECT_FALSE(daemon::is_loopback_endpoint("tcp://*:5571"));
  EXPECT_FALSE(daemon::is_loopback_endpoint("tcp://0.0.0.0:5571"));
  EXPECT_FALSE(daemon::is_loopback_endpoint("tcp://192.168.1.4:5571"));
  EXPECT_FALSE(daemon::is_loopback_endpoint("tcp://127.example.com:5571"));
  daemon::DaemonConfig c;
  c.model_path = write_library("daemon-remote");
  c.sub_endpoints = {"tcp://127.0.0.1:1"};
  c.pub_endpoint = "tcp://127.0.0.1:*";
  c.control_endpoint = "tcp://*:0";
  EXPECT_THROW(daemon::Daemon{c}, daemon::ConfigError);
  c.control_endpoint = "tcp://127.0.0.1:*";
  c.style = "sprightly";
  try {
    daemon::Daemon d{c};
    ADD_FAILURE() << "an unknown --style started";
  } catch (const daemon::ConfigError& e) {
    // The styles the model has, as the control reply lists them.
    const std::string what = e.what();
    EXPECT_NE(what.find("style 'sprightly' is not in " + c.model_path + " (it has: "),
              std::string::npos)
        << what;
    EXPECT_NE(what.find("elderly"), std::string::npos) << what;
  }
}

TEST(DaemonStartup, RefusesAMatchRateOutsideZeroToAThousandHertz) {
  daemon::DaemonConfig c;
  c.model_path = write_library("daemon-match-hz");
  c.sub_endpoints = {"tcp://127.0.0.1:1"};
  c.pub_endpoint = "tcp://127.0.0.1:*";
  c.control_endpoint = "tcp://127.0.0.1:*";
  for (const float bad : {-1.0f, 1001.0f, std::numeric_limits<float>::quiet_NaN(),
                          std::numeric_limits<float>::infinity()}) {
    c.match_hz = bad;
    try {
      daemon::Daemon d{c};
      ADD_FAILURE() << "match_hz " << bad << " was accepted";
    } catch (const daemon::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("match_hz"), std::string::npos) << e.what();
    }
  }
  for (const float good : {0.0f, 45.0f, 1000.0f}) {
    c.match_hz = good;
    EXPECT_NO_THROW(daemon::Daemon{c}) << good;
  }
}

}  // namespace
}  // namespace restyle
