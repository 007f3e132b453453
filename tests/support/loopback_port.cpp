// SPDX-License-Identifier: MIT
#include "loopback_port.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <stdexcept>

namespace restyle::test {
namespace {

// Binds a loopback TCP socket to `port` (0: one the kernel picks), closes
// it and returns the port it had, or -1 when it could not be bound.
int try_bind(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  socklen_t len = sizeof a;
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  ::close(fd);
  return ok ? ntohs(a.sin_port) : -1;
}

}  // namespace

int ephemeral_port_low() {
  int low = 32768;
  std::ifstream range("/proc/sys/net/ipv4/ip_local_port_range");
  if (!(range >> low)) low = 32768;
  return low;
}

int free_loopback_port(const std::vector<int>& taken) {
  const int ephemeral_low = ephemeral_port_low();
  // Seeded by the process id, so two programs started together (ctest -j2)
  // do not walk the same sequence.
  static std::uint32_t seed = static_cast<std::uint32_t>(::getpid()) * 2654435761u;
  const int low = 10000;
  const bool below = ephemeral_low - low >= 1000;
  for (int attempt = 0; attempt < 200; ++attempt) {
    int port = 0;
    if (below) {
      seed = seed * 1664525u + 1013904223u;
      port = low + static_cast<int>((seed >> 8) % static_cast<std::uint32_t>(ephemeral_low - low));
    }
    if (std::find(taken.begin(), taken.end(), port) != taken.end()) continue;
    port = try_bind(port);
    if (port > 0 && std::find(taken.begin(), taken.end(), port) == taken.end()) return port;
  }
  throw std::runtime_error("no free loopback port in 200 tries");
}

}  // namespace restyle::test
