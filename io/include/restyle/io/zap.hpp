// SPDX-License-Identifier: MIT
// ZeroMQ's ZAP (RFC 27) for CURVE servers: a REP socket bound to
// inproc://zeromq.zap.01 in the server socket's context is asked, at each
// handshake, whether the client may in. restyled answers in its poll loop,
// restyle-replay play from a thread of its own (ZapHandler).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

namespace restyle::io {

struct ZapRequest {
  std::string request_id, domain, address, mechanism;
  std::string key;  // CURVE: the client's 32-byte public key; empty otherwise
};

// Reads one request from `zap` without waiting; false when none is waiting.
// A request of another ZAP version or too few parts comes back with an empty
// key (refused by zap_key_allowed); parts past 16 are read and dropped.
bool read_zap_request(zmq::socket_t& zap, ZapRequest& request);

// True when `request` is CURVE with a 32-byte key that `keys` (binary, as
// read_client_keys gives them) holds.
bool zap_key_allowed(const ZapRequest& request, const std::vector<std::string>& keys);

// Answers `request`: status 200 when allowed, else 400 "client key not allowed".
void send_zap_reply(zmq::socket_t& zap, const ZapRequest& request, bool allowed);

// A ZAP handler on a thread of its own that lets in the CURVE clients whose
// keys are in `keys`, for every CURVE server socket of `context`. Bound in
// the constructor (throws zmq::error_t when another handler is bound there),
// so make it before the server socket binds; stopped and joined by the
// destructor, which must run before the context is closed (the context waits
// for the handler's socket). Its thread takes no signals.
class ZapHandler {
 public:
  ZapHandler(zmq::context_t& context, std::vector<std::string> keys);
  ~ZapHandler();
  ZapHandler(const ZapHandler&) = delete;
  ZapHandler& operator=(const ZapHandler&) = delete;
  std::uint64_t refused() const { return refused_.load(); }

 private:
  zmq::socket_t socket_;
  std::vector<std::string> keys_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> refused_{0};
  std::thread thread_;
};

}  // namespace restyle::io
