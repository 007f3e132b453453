// SPDX-License-Identifier: MIT
// A loopback TCP port for another process to bind, for the tests that start
// restyled (tests/daemon/fault_test.cpp) and for the load generator
// (bench/load.cpp).
#pragma once

#include <vector>

namespace restyle::test {

// A port on 127.0.0.1 that could be bound just now and is none of `taken`.
// Chosen at random below the kernel's ephemeral range
// (/proc/sys/net/ipv4/ip_local_port_range): a port the kernel handed out
// for a bind to port 0, once closed, can be given again as the local end of
// any outgoing connection on the machine (another test's, under ctest -j2,
// or the child's own) before the child binds it, and the child then fails
// with "Address already in use". Ports below the range are never handed out
// that way. Where the range starts too low to leave 1,000 ports under it,
// the kernel's pick. Throws std::runtime_error when 200 tries find none.
// Called from one thread at a time (its random sequence is shared state).
int free_loopback_port(const std::vector<int>& taken = {});

// The first port of the kernel's ephemeral range (32768 if unreadable).
int ephemeral_port_low();

}  // namespace restyle::test
