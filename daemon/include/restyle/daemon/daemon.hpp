// SPDX-License-Identifier: MIT
#pragma once

#include <csignal>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace restyle::daemon {

// Everything `restyled` is started with (docs/PROTOCOL.md describes the
// sockets). Endpoints are ZeroMQ endpoint strings.
struct DaemonConfig {
  std::string model_path;                                 // a style library file (.rslib)
  std::vector<std::string> sub_endpoints;                 // capture sources, connected (SUB)
  std::string pub_endpoint = "tcp://127.0.0.1:5570";      // restyled frames, bound (XPUB)
  std::string control_endpoint = "tcp://127.0.0.1:5571";  // control, bound (REP)
  // The control socket has no authentication yet: it is bound to a loopback or
  // ipc:// address unless this is set.
  bool allow_remote_control = false;
  std::string style;                // initial style of every subject, "" = none
  float weight = 1.0f;              // initial weight, 0..1
  double subject_timeout_s = 10.0;  // a subject silent this long is forgotten
  int max_subjects = 32;            // tracked at once; the longest idle is evicted
  // ZMQ_MAXMSGSIZE of the inputs: a larger message makes libzmq drop the
  // connection (the daemon counts it as "oversized" and reconnects).
  std::int64_t max_message_bytes = 1 << 20;
  int sub_hwm = 1000;              // messages queued per input before libzmq drops
  int pub_hwm = 1000;              // messages queued per downstream subscriber before drops
  double skeleton_repeat_s = 1.0;  // every skeleton is republished this often
};

// A bad setting or a socket that cannot be bound/connected; what() names it.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// True for tcp:// on 127.0.0.0/8, localhost or [::1], and for ipc:// and inproc://.
bool is_loopback_endpoint(std::string_view endpoint);

// The live filter service: subscribes to capture streams, restyles every
// subject's frames with the shared model, republishes them, and answers
// control requests, all on the thread that calls run().
class Daemon {
 public:
  // Validates `config`, loads the model (restyle::io::FileError naming the
  // file and the problem) and binds/connects every socket (ConfigError).
  explicit Daemon(DaemonConfig config);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Serves until `stop` becomes non-zero, then handles the frames already
  // received and returns (within about 100 ms plus that). Whenever
  // `*reload_generation` changes (a SIGHUP handler increments it), the model
  // file is reloaded; a failed reload keeps the old model and logs why.
  void run(const volatile std::sig_atomic_t& stop,
           const volatile std::sig_atomic_t* reload_generation = nullptr);

  // The bound addresses, with any wildcard port resolved
  // ("tcp://127.0.0.1:*" -> "tcp://127.0.0.1:41234").
  const std::string& pub_endpoint() const;
  const std::string& control_endpoint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace restyle::daemon
