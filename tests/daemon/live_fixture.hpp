// SPDX-License-Identifier: MIT
// What the reliability tests (hostile_test, fault_test, curve_test) share: a
// walk library trained from the synthetic walker, a Daemon on its own thread
// on loopback, a source publisher, a sink and a control client. Every wait is
// a poll with a deadline; nothing sleeps longer than a poll.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"
#include "restyle/daemon/daemon.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/stream.hpp"
#include "support/test_support.hpp"

namespace restyle::live_test {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// normal -> elderly on the synthetic walk, 8 samples a step (small and quick
// to train; the same code as a full model). Trained once per process.
inline const StyleLibrary& walk_library() {
  static const StyleLibrary lib = [] {
    SynthOptions base;
    base.duration_s = 8;
    base.noise_deg = 0.5;
    const Motion normal = synthesize_gait(base);
    SynthOptions t = base;
    t.style = style_preset("elderly");
    t.seed = 2;
    const Motion elderly = synthesize_gait(t);
    TrainOptions o;
    o.samples_per_step = 8;
    StyleLibrary l;
    l.skeleton = normal.skeleton;
    const std::vector<const Motion*> bp{&normal}, tp{&elderly};
    l.actions.push_back(build_action_model("walk", "normal", bp, o));
    l.actions.back().offsets.push_back(train_offset(l.actions.back(), bp, tp, "elderly", o));
    return l;
  }();
  return lib;
}

inline std::string write_walk_library(const std::string& tag) {
  const std::string path = test::temp_dir(tag) + "/walk.rslib";
  io::save_library(path, walk_library());
  return path;
}

// A walk of `seconds` at 30 fps, the performer's own heading and tempo.
inline Motion walk(double seconds, double heading_deg, double tempo, std::uint64_t seed) {
  SynthOptions o;
  o.duration_s = seconds;
  o.heading_deg = heading_deg;
  o.style.tempo = tempo;
  o.noise_deg = 0.5;
  o.seed = seed;
  return synthesize_gait(o);
}

inline constexpr std::int64_t kEpochUs = 1700000000000000;

inline v1::Frame frame_of(const Motion& m, int row, std::uint64_t number, std::int64_t time_us) {
  v1::Frame f;
  f.set_version(io::kStreamProtocolVersion);
  f.set_skeleton_id(m.skeleton.layout_id());
  f.set_frame_number(number);
  f.set_capture_time_us(time_us);
  for (Eigen::Index c = 0; c < m.values.cols(); ++c)
    f.add_channels(static_cast<float>(m.values(row, c)));
  return f;
}

inline std::string skeleton_payload(const std::string& subject, const Skeleton& s) {
  v1::SkeletonUpdate u;
  u.set_version(io::kStreamProtocolVersion);
  u.set_subject(subject);
  io::skeleton_to_proto(s, u.mutable_skeleton());
  u.set_nominal_frame_rate_hz(30);
  return u.SerializeAsString();
}

struct Message {
  std::string topic;
  std::string payload;
};

inline std::optional<Message> receive(zmq::socket_t& s, std::chrono::milliseconds timeout) {
  zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
  if (zmq::poll(&item, 1, timeout) <= 0) return std::nullopt;
  zmq::message_t t, p;
  if (io::recv_envelope(s, t, p) < 1) return std::nullopt;
  return Message{t.to_string(), p.to_string()};
}

inline std::uint64_t count(const google::protobuf::RepeatedPtrField<v1::ReasonCount>& list,
                           const std::string& reason) {
  for (const auto& rc : list)
    if (rc.reason() == reason) return rc.count();
  return 0;
}

// A Daemon serving `model` on its own thread; stop() (or the destructor)
// raises the flag and joins.
class RunningDaemon {
 public:
  explicit RunningDaemon(daemon::DaemonConfig c)
      : daemon_(std::make_unique<daemon::Daemon>(std::move(c))),
        thread_([this] { daemon_->run(stop_); }) {}
  ~RunningDaemon() { stop(); }
  void stop() {
    if (!thread_.joinable()) return;
    stop_ = 1;
    thread_.join();
  }
  daemon::Daemon& operator*() { return *daemon_; }
  daemon::Daemon* operator->() { return daemon_.get(); }

 private:
  std::unique_ptr<daemon::Daemon> daemon_;
  volatile std::sig_atomic_t stop_ = 0;
  std::thread thread_;
};

inline daemon::DaemonConfig loopback_config(const std::string& model,
                                            std::vector<std::string> sources) {
  daemon::DaemonConfig c;
  c.model_path = model;
  c.sub_endpoints = std::move(sources);
  c.pub_endpoint = "tcp://127.0.0.1:*";
  c.control_endpoint = "tcp://127.0.0.1:*";
  c.style = "elderly";
  c.subject_timeout_s = 60;
  return c;
}

// One REQ round trip; nullopt when no reply came within `timeout` (the socket
// is then unusable: REQ waits for its reply forever, so make a new one).
inline std::optional<v1::ControlReply> request(zmq::socket_t& req, const v1::ControlRequest& r,
                                               std::chrono::milliseconds timeout = 3s) {
  req.send(zmq::buffer(r.SerializeAsString()), zmq::send_flags::none);
  zmq::pollitem_t item{req.handle(), 0, ZMQ_POLLIN, 0};
  if (zmq::poll(&item, 1, timeout) <= 0) return std::nullopt;
  zmq::message_t m;
  (void)req.recv(m);
  v1::ControlReply reply;
  if (!reply.ParseFromArray(m.data(), static_cast<int>(m.size()))) return std::nullopt;
  return reply;
}

inline v1::ControlRequest stats_request() {
  v1::ControlRequest r;
  r.set_version(io::kStreamProtocolVersion);
  r.mutable_stats();
  return r;
}

}  // namespace restyle::live_test
