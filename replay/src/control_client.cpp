// SPDX-License-Identifier: MIT
#include "restyle/replay/control_client.hpp"

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <zmq.hpp>

#include "restyle/io/stream.hpp"
#include "restyle/replay/player.hpp"  // UsageError

namespace restyle::replay {
namespace {

std::string fmt(const char* format, double v) {
  char b[64];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

std::string latency(const v1::LatencyStats& l) {
  return "count=" + std::to_string(l.count()) + " p50=" + fmt("%.0f", l.p50_us()) +
         " p99=" + fmt("%.0f", l.p99_us()) + " p999=" + fmt("%.0f", l.p999_us()) +
         " max=" + fmt("%.0f", l.max_us());
}

std::string reasons(const google::protobuf::RepeatedPtrField<v1::ReasonCount>& r) {
  if (r.empty()) return "none";
  std::string out;
  for (const v1::ReasonCount& c : r)
    out += (out.empty() ? "" : " ") + c.reason() + "=" + std::to_string(c.count());
  return out;
}

std::string subject_line(const v1::SubjectStatus& s) {
  return "subject " + s.subject() + " style=" + (s.style().empty() ? "none" : s.style()) +
         " target_weight=" + fmt("%.3g", s.target_weight()) + " weight=" + fmt("%.3g", s.weight()) +
         " bypass=" + (s.bypass() ? "on" : "off") +
         " action=" + (s.action().empty() ? "none" : s.action()) +
         " skeleton_matches=" + (s.skeleton_matches() ? "yes" : "no") +
         " frames_in=" + std::to_string(s.frames_in()) +
         " frames_restyled=" + std::to_string(s.frames_restyled()) +
         " last_frame_number=" + std::to_string(s.last_frame_number()) +
         // Last: the reason is free text.
         (s.mismatch().empty() ? std::string() : " mismatch=" + s.mismatch()) + "\n";
}

}  // namespace

v1::ControlReply control_request(const std::string& endpoint, v1::ControlRequest request,
                                 double timeout_s, const CurveClient& curve) {
  request.set_version(io::kStreamProtocolVersion);
  if (const std::string p = io::endpoint_problem(endpoint); !p.empty())
    throw UsageError("--control " + endpoint + ": " + p);
  zmq::context_t context{1};
  zmq::socket_t req{context, zmq::socket_type::req};
  req.set(zmq::sockopt::linger, 0);
  apply_curve_client(req, curve);
  try {
    io::retrying_eintr([&] { req.connect(endpoint); });
  } catch (const zmq::error_t& e) {
    throw std::runtime_error("cannot connect to " + endpoint + ": " + e.what());
  }
  const std::string bytes = request.SerializeAsString();
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::milliseconds>(
                                             std::chrono::duration<double>(timeout_s));
  // REQ queues the request until the connection is up, so send never blocks long.
  try {
    io::retrying_eintr([&] { (void)req.send(zmq::buffer(bytes), zmq::send_flags::dontwait); });
  } catch (const zmq::error_t& e) {
    throw std::runtime_error("cannot send the request to " + endpoint + ": " + e.what());
  }
  zmq::pollitem_t item{req.handle(), 0, ZMQ_POLLIN, 0};
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    try {
      if (zmq::poll(&item, 1, left) > 0) {
        zmq::message_t msg;
        (void)req.recv(msg, zmq::recv_flags::none);
        v1::ControlReply reply;
        if (!reply.ParseFromArray(msg.data(), static_cast<int>(msg.size())))
          throw std::runtime_error("the reply from " + endpoint +
                                   " is not a restyle.v1.ControlReply");
        return reply;
      }
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw std::runtime_error(endpoint + ": " + e.what());
      break;
    }
  }
  throw std::runtime_error("no reply from " + endpoint + " within " + fmt("%g", timeout_s) +
                           " s. Is restyled running with --control " + endpoint + "? " +
                           curve_client_hint(curve));
}

std::string format_stats(const v1::ControlReply& r) {
  const v1::Stats& s = r.stats();
  std::string out;
  const auto line = [&](const std::string& k, const std::string& v) { out += k + " " + v + "\n"; };
  line("model", r.model_path());
  line("frames_in", std::to_string(s.frames_in()));
  line("frames_out", std::to_string(s.frames_out()));
  line("frames_restyled", std::to_string(s.frames_restyled()));
  line("frames_passed_through", std::to_string(s.frames_passed_through()));
  line("frames_dropped", std::to_string(s.frames_dropped()));
  line("passed_through", reasons(s.passed_through()));
  line("dropped", reasons(s.dropped()));
  line("capture_to_publish_us", latency(s.capture_to_publish()));
  line("processing_us", latency(s.processing()));
  line("skeletons_in", std::to_string(s.skeletons_in()));
  line("skeletons_rejected", std::to_string(s.skeletons_rejected()));
  line("eos_in", std::to_string(s.eos_in()));
  line("subjects_forgotten", std::to_string(s.subjects_forgotten()));
  line("subjects_evicted", std::to_string(s.subjects_evicted()));
  line("control_requests", std::to_string(s.control_requests()));
  line("control_errors", std::to_string(s.control_errors()));
  line("reloads", std::to_string(s.reloads()));
  line("reload_failures", std::to_string(s.reload_failures()));
  line("control_clients_refused", std::to_string(s.control_clients_refused()));
  line("subscribers_refused", std::to_string(s.subscribers_refused()));
  line("frames_sent_from_buffers", std::to_string(s.frames_sent_from_buffers()));
  line("frames_sent_own_message", std::to_string(s.frames_sent_own_message()));
  line("send_buffers_held", std::to_string(s.send_buffers_held()));
  line("uptime_s", fmt("%.1f", s.uptime_s()));
  for (const v1::SubjectStatus& st : r.subjects()) out += subject_line(st);
  return out;
}

std::string format_list(const v1::ControlReply& r) {
  std::string out = "model " + r.model_path() + "\nstyles";
  for (const std::string& s : r.styles()) out += " " + s;
  out += "\nactions";
  for (const std::string& a : r.actions()) out += " " + a;
  out += "\n";
  for (const v1::SubjectStatus& st : r.subjects()) out += subject_line(st);
  return out;
}

}  // namespace restyle::replay
