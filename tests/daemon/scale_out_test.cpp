// SPDX-License-Identifier: MIT
// Scale-out (docs/BENCHMARKS.md): several restyled processes share the
// subjects of the same sources by subject-name prefix, with nothing but
// ZeroMQ subscriptions doing the split. Two daemons on loopback, one source;
// every wait is a zmq::poll with a timeout.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "daemon/control_request.hpp"
#include "restyle/daemon/daemon.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/stream.hpp"
#include "support/test_support.hpp"

namespace restyle {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// Two joints, one action "walk" with one style "elderly": enough for the
// daemon to load; the split does not depend on what the filter does.
Skeleton two_joints() {
  Skeleton s;
  Joint hips;
  hips.name = "Hips";
  hips.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                   Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  hips.offset = {0, 90, 0};
  Joint spine;
  spine.name = "Spine";
  spine.parent = 0;
  spine.offset = {0, 10, 0};
  spine.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  spine.first_channel = 6;
  spine.has_end_site = true;
  spine.end_site = {0, 5, 0};
  s.joints = {hips, spine};
  return s;
}

std::string write_model() {
  StyleLibrary lib;
  lib.skeleton = two_joints();
  const int channels = lib.skeleton.channel_count();
  ActionModel a;
  a.name = "walk";
  a.base_style = "normal";
  a.steps_per_cycle = 2;
  a.samples_per_step = 4;
  const int rows = a.cycle_samples();
  a.reference_cycle = MotionMatrix::Zero(rows, channels);
  for (int r = 0; r < rows; ++r)
    for (int c = 3; c < channels; ++c) a.reference_cycle(r, c) = 10 * std::sin(0.9 * r + c);
  a.boundary_poses = a.reference_cycle.topRows(2);
  a.channel_mean = Eigen::VectorXd::Zero(channels);
  a.channel_std = Eigen::VectorXd::Ones(channels);
  a.phi_channels.assign(static_cast<std::size_t>(channels), 0);
  for (int c = 6; c < channels; ++c) a.phi_channels[static_cast<std::size_t>(c)] = 1;
  a.step_period_s = 0.5;
  a.step_mean_s = 0.5;
  a.step_std_s = 0.05;
  StyleOffset o;
  o.from_style = "normal";
  o.to_style = "elderly";
  o.mask.assign(static_cast<std::size_t>(channels), 0);
  o.gamma = MotionMatrix::Zero(rows, channels);
  for (int c = 6; c < channels; ++c) o.mask[static_cast<std::size_t>(c)] = 1;
  o.cutoff_harmonics = 4;
  o.base_cycles = 3;
  o.target_cycles = 3;
  o.target_step_s = 0.6;
  a.offsets.push_back(o);
  lib.actions.push_back(a);
  const std::string path = test::temp_dir("scale_out") + "/lib.rslib";
  io::save_library(path, lib);
  return path;
}

struct Message {
  std::string topic, payload;
};

std::optional<Message> receive(zmq::socket_t& s, std::chrono::milliseconds timeout) {
  zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
  if (zmq::poll(&item, 1, timeout) <= 0) return std::nullopt;
  zmq::message_t t, p;
  if (io::recv_envelope(s, t, p) < 1) return std::nullopt;
  return Message{t.to_string(), p.to_string()};
}

// One daemon on its own thread, its output read by its own sink.
struct Served {
  std::unique_ptr<daemon::Daemon> daemon;
  volatile std::sig_atomic_t stop = 0;
  std::thread thread;
  zmq::socket_t sink, control;

  Served(zmq::context_t& ctx, const std::string& model, const std::string& source,
         std::vector<std::string> prefixes)
      : sink(ctx, zmq::socket_type::sub), control(ctx, zmq::socket_type::req) {
    daemon::DaemonConfig c;
    c.model_path = model;
    c.sub_endpoints = {source};
    c.pub_endpoint = "tcp://127.0.0.1:*";
    c.control_endpoint = "tcp://127.0.0.1:*";
    c.subject_prefixes = std::move(prefixes);
    daemon = std::make_unique<daemon::Daemon>(c);
    thread = std::thread([this] { daemon->run(stop); });
    sink.set(zmq::sockopt::linger, 0);
    sink.set(zmq::sockopt::rcvhwm, 100000);
    sink.set(zmq::sockopt::subscribe, "");
    sink.connect(daemon->pub_endpoint());
    control.set(zmq::sockopt::linger, 0);
    control.connect(daemon->control_endpoint());
  }
  ~Served() {
    stop = 1;
    if (thread.joinable()) thread.join();
  }

  v1::ControlReply stats() {
    v1::ControlRequest req;
    req.set_version(io::kStreamProtocolVersion);
    req.mutable_stats();
    return test::control_request(control, req, 3s);
  }
};

TEST(ScaleOut, TwoDaemonsSplitSubjectsByPrefixWithNoOverlapAndNoLoss) {
  const std::string model = write_model();
  zmq::context_t ctx(1);
  zmq::socket_t source(ctx, zmq::socket_type::pub);
  source.set(zmq::sockopt::linger, 0);
  source.set(zmq::sockopt::sndhwm, 100000);
  source.bind("tcp://127.0.0.1:*");
  const std::string source_ep = source.get(zmq::sockopt::last_endpoint);

  // Daemon A serves two prefixes, daemon B one; "a-" and "ab-" would not be
  // prefix-free (ab-1 would go to both), so the sets are chosen so.
  Served a(ctx, model, source_ep, {"a-", "c-"});
  Served b(ctx, model, source_ep, {"b-"});
  const std::vector<std::string> subjects = {"a-1", "a-2", "b-1", "b-2", "b-3", "c-1"};
  const auto owner = [](const std::string& s) { return s[0] == 'b' ? 1 : 0; };

  v1::SkeletonUpdate u;
  u.set_version(io::kStreamProtocolVersion);
  io::skeleton_to_proto(two_joints(), u.mutable_skeleton());
  // Handshake: announce every subject until each daemon has sent back the
  // skeletons of its own subjects (both connections of both daemons are up).
  std::set<std::string> back[2];
  const auto deadline = Clock::now() + 10s;
  while ((back[0].size() < 3 || back[1].size() < 3) && Clock::now() < deadline) {
    for (const std::string& s : subjects) {
      u.set_subject(s);
      ASSERT_TRUE(io::send_envelope(source, io::skeleton_topic(s), u.SerializeAsString()));
    }
    Served* served[2] = {&a, &b};
    for (int d = 0; d < 2; ++d)
      while (auto m = receive(served[d]->sink, 30ms))
        if (m->topic.rfind("skeleton/", 0) == 0) back[d].insert(m->topic.substr(9));
  }
  ASSERT_EQ(back[0], (std::set<std::string>{"a-1", "a-2", "c-1"}));
  ASSERT_EQ(back[1], (std::set<std::string>{"b-1", "b-2", "b-3"}));

  const int n = 200;
  const std::uint64_t id = two_joints().layout_id();
  for (int i = 1; i <= n; ++i) {
    for (const std::string& s : subjects) {
      v1::Frame f;
      f.set_version(io::kStreamProtocolVersion);
      f.set_subject(s);
      f.set_skeleton_id(id);
      f.set_frame_number(static_cast<std::uint64_t>(i));
      f.set_capture_time_us(1'000'000 + i * 33'333);
      for (int c = 0; c < 9; ++c) f.add_channels(static_cast<float>(i % 13) + 0.25f * c);
      ASSERT_TRUE(io::send_envelope(source, io::frame_topic(s), f.SerializeAsString()));
    }
  }

  // Every frame of a subject comes out of its owner only, in order, once.
  std::map<std::string, std::vector<std::uint64_t>> got[2];
  std::size_t total = 0;
  const auto until = Clock::now() + 10s;
  Served* served[2] = {&a, &b};
  while (total < subjects.size() * n && Clock::now() < until) {
    for (int d = 0; d < 2; ++d) {
      while (auto m = receive(served[d]->sink, 10ms)) {
        if (m->topic.rfind("frame/", 0) != 0) continue;
        v1::Frame f;
        ASSERT_TRUE(f.ParseFromString(m->payload));
        got[d][f.subject()].push_back(f.frame_number());
        ++total;
      }
    }
  }
  for (const std::string& s : subjects) {
    const int d = owner(s);
    ASSERT_EQ(got[d][s].size(), static_cast<std::size_t>(n)) << s << " lost frames";
    for (int i = 0; i < n; ++i)
      EXPECT_EQ(got[d][s][static_cast<std::size_t>(i)], static_cast<std::uint64_t>(i + 1)) << s;
    EXPECT_EQ(got[1 - d].count(s), 0u) << s << " came out of both daemons";
  }

  // Each daemon saw, tracks and counts its own subjects only.
  for (int d = 0; d < 2; ++d) {
    const v1::ControlReply reply = served[d]->stats();
    EXPECT_EQ(reply.stats().frames_in(), 3u * n);
    EXPECT_EQ(reply.stats().frames_out(), 3u * n);
    EXPECT_EQ(reply.stats().frames_dropped(), 0u);
    std::set<std::string> tracked;
    for (const auto& st : reply.subjects()) tracked.insert(st.subject());
    EXPECT_EQ(tracked, back[d]);
  }
}

TEST(ScaleOut, RejectsAPrefixThatNoSubjectNameCanStartWith) {
  daemon::DaemonConfig c;
  c.model_path = write_model();
  c.sub_endpoints = {"tcp://127.0.0.1:5999"};
  c.pub_endpoint = "tcp://127.0.0.1:*";
  c.control_endpoint = "tcp://127.0.0.1:*";
  c.subject_prefixes = {"stage/a"};
  try {
    daemon::Daemon d(c);
    ADD_FAILURE() << "accepted a prefix with '/'";
  } catch (const daemon::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("stage/a"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace restyle
