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
  // ZeroMQ CURVE on the control socket (io/include/restyle/io/curve_keys.hpp
  // describes the files): the daemon's secret key file and a folder of the
  // client public keys allowed in; a client with any other key gets no
  // connection. Required, both, when control_endpoint is not loopback or
  // ipc://; optional there.
  std::string control_curve_secret;
  std::string control_curve_clients;
  // Optional CURVE on the stream sockets. Output: the XPUB is a CURVE server
  // with this secret key file and lets in only the subscribers whose public
  // key is in the folder (both or neither). Input: the SUB connects as a
  // CURVE client with this key pair to sources whose public key is in the
  // public key file (both or neither; every --sub then needs CURVE).
  std::string output_curve_secret;
  std::string output_curve_clients;
  std::string input_curve_secret;
  std::string input_curve_server;
  std::string style;    // initial style of every subject, "" = none
  float weight = 1.0f;  // initial weight, 0..1
  // Pose matching about this often a subject, Hz (LiveOptions::match_hz;
  // 0 = on every frame). Applies to every model served, reloads included.
  float match_hz = 45.0f;
  double subject_timeout_s = 10.0;  // a subject silent this long is forgotten
  int max_subjects = 32;            // tracked at once; the longest idle is evicted
  // ZMQ_MAXMSGSIZE of the inputs: a larger message makes libzmq drop the
  // connection (the daemon counts it as "oversized" and reconnects).
  std::int64_t max_message_bytes = 1 << 20;
  int sub_hwm = 1000;              // messages queued per input before libzmq drops
  int pub_hwm = 1000;              // messages queued per downstream subscriber before drops
  double skeleton_repeat_s = 1.0;  // every skeleton is republished this often
  // Subject name prefixes this daemon serves (frame/P, skeleton/P and eos/P
  // subscribed for each); empty = every subject. Several daemons given
  // prefix-free sets split the subjects between them (docs/BENCHMARKS.md).
  std::vector<std::string> subject_prefixes;
};

// A bad setting or a socket that cannot be bound/connected; what() names it.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// True for tcp:// on 127.0.0.0/8, localhost or [::1], and for ipc:// and inproc://.
bool is_loopback_endpoint(std::string_view endpoint);

// True when a control socket bound to `endpoint` must use CURVE: any address
// that is not loopback, ipc:// or inproc://.
inline bool control_needs_curve(std::string_view endpoint) {
  return !is_loopback_endpoint(endpoint);
}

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

  // The entry points of the fuzz targets (fuzz/): one input message
  // [topic, payload] handled as if it had arrived on an input socket (its
  // output is published as usual), and one control request answered with the
  // serialised ControlReply, as the control socket would. Same thread as
  // run(), never while it runs.
  void handle_input(std::string_view topic, std::string_view payload);
  std::string handle_control(std::string_view request);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace restyle::daemon
