// SPDX-License-Identifier: MIT
// endpoint_problem: a tcp:// port libzmq would cut to 16 bits is named; any
// other endpoint is left to libzmq.
#include <gtest/gtest.h>

#include <string>

#include "restyle/io/stream.hpp"

namespace restyle::io {
namespace {

TEST(EndpointProblem, APortPast65535IsNamed) {
  for (const char* ep : {"tcp://127.0.0.1:65536", "tcp://127.0.0.1:99999", "tcp://*:123456",
                         "tcp://[::1]:70000", "tcp://localhost:18446744073709551617"}) {
    const std::string p = endpoint_problem(ep);
    const std::string port = std::string(ep).substr(std::string(ep).rfind(':') + 1);
    EXPECT_EQ(p, "port " + port + " is out of range (0 to 65535, or * for any free one)") << ep;
  }
}

TEST(EndpointProblem, EverythingElseIsLeftToLibzmq) {
  for (const char* ep :
       {"tcp://127.0.0.1:5560", "tcp://127.0.0.1:65535", "tcp://127.0.0.1:0", "tcp://*:*",
        "tcp://127.0.0.1:*", "tcp://[::1]:5560", "tcp://eth0;192.168.1.5:5560",
        "tcp://127.0.0.1:000000005560", "ipc:///tmp/restyle.sock", "inproc://x:99999",
        "tcp://127.0.0.1", "tcp://[::1]", ""})
    EXPECT_EQ(endpoint_problem(ep), "") << ep;
}

TEST(EndpointProblem, APortThatIsNoNumberIsNamed) {
  for (const auto& [ep, port] :
       std::vector<std::pair<std::string, std::string>>{{"tcp://127.0.0.1:55a", "55a"},
                                                        {"tcp://127.0.0.1:-1", "-1"},
                                                        {"tcp://127.0.0.1:5560x", "5560x"},
                                                        {"tcp://127.0.0.1:", ""},
                                                        {"tcp://127.0.0.1: 5560", " 5560"}})
    EXPECT_EQ(endpoint_problem(ep), "port '" + port + "' is not a number from 0 to 65535, or *")
        << ep;
}

}  // namespace
}  // namespace restyle::io
