// SPDX-License-Identifier: MIT
#pragma once

#include <string>
#include <zmq.hpp>

namespace restyle::replay {

// CURVE on restyle-replay's client sockets, for a restyled whose output or
// control socket uses it (`--output-curve-*`, `--control-curve-*`;
// docs/PROTOCOL.md section 1). Both files are in the form
// `restyled --curve-keygen` writes (io/include/restyle/io/curve_keys.hpp).
struct CurveClient {
  std::string server_key_file;  // restyled's public key (its FILE.pub)
  std::string key_file;         // this client's key pair (mode 0600); restyled must
                                // hold its public key in the allowed folder
  bool enabled() const { return !server_key_file.empty() || !key_file.empty(); }
};

// Throws UsageError when only one of the two files is given.
void check_curve_client(const CurveClient& curve);

// Sets the CURVE client options of `socket` (before it connects) when
// `curve` is enabled; does nothing otherwise. Throws as check_curve_client,
// io::KeyFileError naming a bad or missing file (never any key), and
// std::runtime_error when libzmq has no CURVE.
void apply_curve_client(zmq::socket_t& socket, const CurveClient& curve);

// What to check when a peer never answers or refuses the handshake: one
// sentence for an error message.
std::string curve_client_hint(const CurveClient& curve);

}  // namespace restyle::replay
