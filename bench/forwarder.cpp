// SPDX-License-Identifier: MIT
// The baseline of the load generator: a bare SUB -> XPUB forwarder with the
// sockets, options, topics and receive calls of restyled
// (daemon/src/daemon.cpp) and nothing else: no decoding, no filter, no
// re-encoding. Every [topic, payload] message received is sent on as it
// is, libzmq's own message with no copy made (as zmq_proxy does), at once
// (--send-batch 1, the default) or, as restyled does, held until N have come
// or the input batch ends (--send-batch N). With no work between messages
// holding them gains nothing (docs/BENCHMARKS.md, stop 10), so the baseline
// sends at once. Until stop 28 it sent a copy of each (zmq_send of the
// bytes: a malloc and a memcpy a part), which made the baseline slower: this
// one moves a median of 1.18 times its frames a second (nine pairs flat
// out, 0.98 to 1.51; docs/BENCHMARKS.md, stop 28).
//
//   forwarder --sub tcp://127.0.0.1:5560 [--sub ...] [--pub tcp://127.0.0.1:5570]
//             [--subjects PREFIX ...] [--sub-hwm 1000] [--pub-hwm 1000]
//             [--max-message-bytes 1048576] [--send-batch 1] [--poll-idle 0]
// SIGINT/SIGTERM end it (exit 0).
#include <CLI/CLI.hpp>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "restyle/io/stream.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> subs;
  std::vector<std::string> prefixes;
  std::string pub_endpoint = "tcp://127.0.0.1:5570";
  int sub_hwm = 1000, pub_hwm = 1000, send_batch = 1, poll_idle = 0;
  std::int64_t max_message_bytes = 1 << 20;
  CLI::App app{"forwarder: restyled's sockets with nothing in between (the benchmark baseline)",
               "forwarder"};
  app.add_option("--sub", subs, "Capture stream to connect to (repeatable)")->required();
  app.add_option("--pub", pub_endpoint, "Endpoint to bind (XPUB)")->capture_default_str();
  app.add_option("--subjects", prefixes, "Subject name prefixes to subscribe to (default: all)");
  app.add_option("--sub-hwm", sub_hwm, "Receive high-water mark")->capture_default_str();
  app.add_option("--pub-hwm", pub_hwm, "Send high-water mark")->capture_default_str();
  app.add_option("--max-message-bytes", max_message_bytes, "ZMQ_MAXMSGSIZE of the input")
      ->capture_default_str();
  app.add_option("--send-batch", send_batch,
                 "Hold up to N messages and send them together, as restyled does (1 = at once)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  app.add_option("--poll-idle", poll_idle,
                 "Also poll N sockets that never get a message, as restyled polls its control, "
                 "monitor and ZAP sockets (3) beside its input and output")
      ->capture_default_str()
      ->check(CLI::Range(0, 16));
  CLI11_PARSE(app, argc, argv);

  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  try {
    zmq::context_t context{1};
    zmq::socket_t sub{context, zmq::socket_type::sub};
    zmq::socket_t pub{context, zmq::socket_type::xpub};
    sub.set(zmq::sockopt::linger, 0);
    sub.set(zmq::sockopt::rcvhwm, sub_hwm);
    sub.set(zmq::sockopt::maxmsgsize, max_message_bytes);
    if (prefixes.empty()) prefixes.emplace_back();
    for (const std::string& p : prefixes)
      for (std::string_view topic :
           {restyle::io::kFrameTopic, restyle::io::kSkeletonTopic, restyle::io::kEosTopic})
        sub.set(zmq::sockopt::subscribe, std::string(topic) + p);
    for (const std::string& ep : subs) sub.connect(ep);
    pub.set(zmq::sockopt::linger, 0);
    pub.set(zmq::sockopt::sndhwm, pub_hwm);
    pub.set(zmq::sockopt::xpub_verbose, 1);
    pub.bind(pub_endpoint);

    zmq::message_t topic, payload, subscription;
    std::vector<zmq::message_t> held_topic(static_cast<std::size_t>(send_batch)),
        held_payload(static_cast<std::size_t>(send_batch));
    std::size_t held = 0;
    const auto send_held = [&] {
      for (std::size_t i = 0; i < held; ++i)
        (void)restyle::io::send_envelope(pub, held_topic[i], held_payload[i]);
      held = 0;
    };
    std::vector<zmq::socket_t> idle;
    std::vector<zmq::pollitem_t> items = {{sub.handle(), 0, ZMQ_POLLIN, 0},
                                          {pub.handle(), 0, ZMQ_POLLIN, 0}};
    for (int i = 0; i < poll_idle; ++i) {
      idle.emplace_back(context, zmq::socket_type::pair);
      idle.back().bind("inproc://forwarder-idle-" + std::to_string(i));
    }
    for (zmq::socket_t& s : idle) items.push_back({s.handle(), 0, ZMQ_POLLIN, 0});
    std::uint64_t forwarded = 0;
    while (!g_stop) {
      try {
        zmq::poll(items.data(), items.size(), std::chrono::milliseconds(100));
        if (items[0].revents & ZMQ_POLLIN) {
          // The same bound as restyled's on_input().
          for (int n = 0; n < 256; ++n) {
            const int parts = restyle::io::recv_envelope(sub, topic, payload);
            if (parts == 0) break;
            if (parts != 2) continue;
            ++forwarded;
            if (send_batch == 1) {
              // The messages received, sent on as they are (as zmq_proxy
              // does): no copy of their bytes, no allocation.
              (void)restyle::io::send_envelope(pub, topic, payload);
              continue;
            }
            held_topic[held].move(topic);
            held_payload[held].move(payload);
            if (++held == held_topic.size()) send_held();
          }
          send_held();
        }
        // Subscriptions are read (XPUB queues them) and ignored.
        if (items[1].revents & ZMQ_POLLIN)
          while (pub.recv(subscription, zmq::recv_flags::dontwait)) {
          }
      } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) continue;
        throw;
      }
    }
    std::fprintf(stderr, "forwarder: %llu messages forwarded\n",
                 static_cast<unsigned long long>(forwarded));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "forwarder: %s\n", e.what());
    return 1;
  }
  return 0;
}
