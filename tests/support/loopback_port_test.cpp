// SPDX-License-Identifier: MIT
// The port picker of the tests that start restyled (and of the load
// generator): its ports can be bound, keep out of the kernel's ephemeral
// range and are none of those already taken.
#include "support/loopback_port.hpp"

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
#include <set>

namespace restyle::test {
namespace {

// Whether a listening loopback socket can be made on `port` now.
bool can_listen_on(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return false;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  const bool ok =
      ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && ::listen(fd, 1) == 0;
  ::close(fd);
  return ok;
}

TEST(LoopbackPort, IsBelowTheEphemeralRangeAndCanBeBound) {
  const int low = ephemeral_port_low();
  if (low - 10000 < 1000)
    GTEST_SKIP() << "ephemeral range starts at " << low << ": the kernel picks";
  std::set<int> seen;
  for (int i = 0; i < 20; ++i) {
    const int port = free_loopback_port();
    EXPECT_GE(port, 10000);
    EXPECT_LT(port, low) << "a port the kernel may hand out to a connection";
    EXPECT_TRUE(can_listen_on(port)) << port;
    seen.insert(port);
  }
  // Drawn at random, not one port again and again.
  EXPECT_GT(seen.size(), 10u);
}

TEST(LoopbackPort, IsNoneOfThoseTaken) {
  const int first = free_loopback_port();
  const int second = free_loopback_port({first});
  EXPECT_NE(second, first);
  for (int i = 0; i < 50; ++i) {
    const int third = free_loopback_port({first, second});
    EXPECT_NE(third, first);
    EXPECT_NE(third, second);
  }
}

}  // namespace
}  // namespace restyle::test
