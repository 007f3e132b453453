// SPDX-License-Identifier: MIT
// ZeroMQ CURVE key files, for restyled's sockets and restyle-replay's
// (docs/PROTOCOL.md section 1).
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace restyle::io {

// A key file is text. The key is either a line of 40 Z85 characters, or the
// form czmq's certificates use (and `restyled --curve-keygen` writes):
//   public-key = "<40 Z85 characters>"
//   secret-key = "<40 Z85 characters>"
// Blank lines, lines starting with '#' and any other "name = value" lines are
// ignored. A bare key line means the secret key in a secret key file and the
// public key in a client key file.
//
// Errors (KeyFileError) name the file and what is wrong; they never contain
// key material.
class KeyFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CurveKeyPair {
  std::string public_z85;  // 40 characters
  std::string secret_z85;  // 40 characters
};

// A program's own key pair from its secret key file (the public key is
// derived from the secret one, and must equal a public-key line if there is
// one). Refused when the file is readable or writable by group or others.
CurveKeyPair read_secret_key_file(const std::string& path);

// The allowed client public keys, as 32-byte binary strings, one per regular
// file in `dir` (files whose name starts with '.' are skipped). Refused: a
// folder or key file that group or others may write (anyone who could add a
// file could let himself in), a file holding a secret key (only public keys
// belong there), a file without exactly one public key, and a folder without
// any key.
std::vector<std::string> read_client_keys(const std::string& dir);

// One public key file (the same rules as a file in the client folder): the
// key, 40 Z85 characters.
std::string read_public_key_file(const std::string& path);

// Writes a fresh key pair: `path` (both keys, mode 0600) and `path`.pub (the
// public key only, mode 0644), through temporary files and renames. Throws
// KeyFileError naming the file.
CurveKeyPair write_key_pair(const std::string& path);

// True when libzmq was built with CURVE (zmq_has("curve")).
bool curve_available();
// What every program says when it is asked for CURVE and curve_available() is false.
inline constexpr const char* kNoCurve =
    "this libzmq was built without CURVE (zmq_has(\"curve\") is false)";

}  // namespace restyle::io
