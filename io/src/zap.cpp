// SPDX-License-Identifier: MIT
#include "restyle/io/zap.hpp"

#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <chrono>

#include "restyle/io/stream.hpp"

namespace restyle::io {

bool read_zap_request(zmq::socket_t& zap, ZapRequest& request) {
  // Version, request id, domain, address, identity, mechanism, then the
  // credentials (CURVE: the client's 32-byte public key).
  std::vector<zmq::message_t> parts;
  zmq::message_t part;
  if (!zap.recv(part, zmq::recv_flags::dontwait)) return false;
  parts.push_back(std::move(part));
  while (parts.back().more() && parts.size() < 16) {
    zmq::message_t next;
    (void)zap.recv(next, zmq::recv_flags::none);
    parts.push_back(std::move(next));
  }
  for (bool more = parts.back().more(); more; more = part.more())
    (void)zap.recv(part, zmq::recv_flags::none);
  const auto text = [&](std::size_t i) {
    return i < parts.size() ? parts[i].to_string() : std::string();
  };
  request.request_id = text(1);
  request.domain = text(2);
  request.address = text(3);
  request.mechanism = text(5);
  request.key = parts.size() >= 7 && text(0) == "1.0" ? text(6) : std::string();
  return true;
}

bool zap_key_allowed(const ZapRequest& request, const std::vector<std::string>& keys) {
  return request.mechanism == "CURVE" && request.key.size() == 32 &&
         std::find(keys.begin(), keys.end(), request.key) != keys.end();
}

void send_zap_reply(zmq::socket_t& zap, const ZapRequest& request, bool allowed) {
  const std::string status = allowed ? "200" : "400";
  const std::string reason = allowed ? "OK" : "client key not allowed";
  (void)zap.send(zmq::buffer(std::string("1.0")), zmq::send_flags::sndmore);
  (void)zap.send(zmq::buffer(request.request_id), zmq::send_flags::sndmore);
  (void)zap.send(zmq::buffer(status), zmq::send_flags::sndmore);
  (void)zap.send(zmq::buffer(reason), zmq::send_flags::sndmore);
  (void)zap.send(zmq::buffer(std::string()), zmq::send_flags::sndmore);  // user id
  (void)zap.send(zmq::buffer(std::string()), zmq::send_flags::none);     // metadata
}

ZapHandler::ZapHandler(zmq::context_t& context, std::vector<std::string> keys)
    : socket_(context, zmq::socket_type::rep), keys_(std::move(keys)) {
  socket_.set(zmq::sockopt::linger, 0);
  retrying_eintr([&] { socket_.bind("inproc://zeromq.zap.01"); });
  // The thread takes no signals (its mask is inherited from here): a Ctrl-C
  // is for the thread that plays, and an EINTR between the parts of a reply
  // would leave the REP socket unable to answer again.
  sigset_t all, before;
  sigfillset(&all);
  pthread_sigmask(SIG_SETMASK, &all, &before);
  thread_ = std::thread([this] {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    while (!stop_.load()) {
      try {
        if (zmq::poll(&item, 1, std::chrono::milliseconds(50)) <= 0) continue;
        ZapRequest request;
        while (read_zap_request(socket_, request)) {
          const bool allowed = zap_key_allowed(request, keys_);
          if (!allowed) ++refused_;
          send_zap_reply(socket_, request, allowed);
        }
      } catch (const zmq::error_t& e) {
        if (e.num() == ETERM) return;  // the context is going away
      } catch (...) {
        // Out of memory for one request: that client's handshake times out;
        // the next one is answered.
      }
    }
  });
  pthread_sigmask(SIG_SETMASK, &before, nullptr);
}

ZapHandler::~ZapHandler() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

}  // namespace restyle::io
