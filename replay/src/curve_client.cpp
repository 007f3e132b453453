// SPDX-License-Identifier: MIT
#include "restyle/replay/curve_client.hpp"

#include <stdexcept>

#include "restyle/io/curve_keys.hpp"
#include "restyle/replay/player.hpp"

namespace restyle::replay {

void check_curve_client(const CurveClient& curve) {
  if (curve.enabled() && (curve.server_key_file.empty() || curve.key_file.empty()))
    throw UsageError(
        "CURVE needs both --curve-server FILE (restyled's public key) and --curve-key FILE "
        "(this client's key pair)");
}

void apply_curve_client(zmq::socket_t& socket, const CurveClient& curve) {
  check_curve_client(curve);
  if (!curve.enabled()) return;
  if (!io::curve_available()) throw std::runtime_error(io::kNoCurve);
  const std::string server = io::read_public_key_file(curve.server_key_file);
  const io::CurveKeyPair own = io::read_secret_key_file(curve.key_file);
  socket.set(zmq::sockopt::curve_serverkey, server);
  socket.set(zmq::sockopt::curve_publickey, own.public_z85);
  socket.set(zmq::sockopt::curve_secretkey, own.secret_z85);
}

std::string curve_client_hint(const CurveClient& curve) {
  if (!curve.enabled())
    return "If restyled uses CURVE there, give --curve-server FILE and --curve-key FILE.";
  return "Check that " + curve.server_key_file +
         " is restyled's public key and that the public key of " + curve.key_file +
         " is in restyled's allowed folder.";
}

}  // namespace restyle::replay
