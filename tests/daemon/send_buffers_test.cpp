// SPDX-License-Identifier: MIT
// The restyled frames' send buffers (daemon/include/restyle/daemon/
// send_buffers.hpp): handed out in turn, given back by libzmq when the last
// copy of a message closes, stepped over while held, declined when too
// large or when every buffer near the cursor is held; and a buffer is never
// handed out again while libzmq may still read it.
#include "restyle/daemon/send_buffers.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>
#include <zmq.hpp>

namespace restyle::daemon {
namespace {

TEST(SendBuffers, AMessageHoldsItsBufferUntilItsLastCopyCloses) {
  SendBuffers buffers;
  EXPECT_EQ(buffers.held(), 0u);
  {
    zmq::message_t msg;
    ASSERT_TRUE(buffers.take(msg, 400));
    EXPECT_EQ(msg.size(), 400u);
    std::memset(msg.data(), 0x5a, msg.size());
    EXPECT_EQ(buffers.held(), 1u);
    zmq::message_t copy;
    copy.copy(msg);  // what XPUB does for a second subscriber
    msg = zmq::message_t();
    EXPECT_EQ(buffers.held(), 1u) << "a copy still reads the buffer";
    EXPECT_EQ(static_cast<const unsigned char*>(copy.data())[399], 0x5a);
  }
  EXPECT_EQ(buffers.held(), 0u);
  EXPECT_EQ(buffers.taken(), 1u);
}

TEST(SendBuffers, DeclinesAFrameLargerThanABufferAndLeavesTheMessageAlone) {
  SendBuffers buffers;
  zmq::message_t msg("kept", 4);
  EXPECT_FALSE(buffers.take(msg, SendBuffers::kBufferBytes + 1));
  EXPECT_EQ(msg.to_string(), "kept");
  EXPECT_EQ(buffers.declined(), 1u);
  EXPECT_EQ(buffers.held(), 0u);
  EXPECT_TRUE(buffers.take(msg, SendBuffers::kBufferBytes));
  EXPECT_EQ(msg.size(), SendBuffers::kBufferBytes);
}

// A message is made in the one passed (the daemon's send queue slot, which a
// failed frame may have left holding a buffer): what that one held is given
// back, not kept alongside.
TEST(SendBuffers, AMessageMadeOverAnotherGivesTheOtherBack) {
  SendBuffers buffers;
  zmq::message_t msg;
  ASSERT_TRUE(buffers.take(msg, 100));
  const void* const first = msg.data();
  ASSERT_TRUE(buffers.take(msg, 200));
  EXPECT_NE(msg.data(), first);
  EXPECT_EQ(msg.size(), 200u);
  EXPECT_EQ(buffers.held(), 1u);
  zmq::message_t own("own", 3);
  ASSERT_TRUE(buffers.take(own, 50));
  EXPECT_EQ(own.size(), 50u);
  EXPECT_EQ(buffers.held(), 2u);
  msg = zmq::message_t();
  own = zmq::message_t();
  EXPECT_EQ(buffers.held(), 0u);
  EXPECT_EQ(buffers.taken(), 3u);
}

// A message written first and sized after: as long as what was written, in a
// buffer held until it closes; a bound larger than a buffer is declined
// before anything is written.
TEST(SendBuffers, AWrittenMessageIsAsLongAsWhatWasWritten) {
  SendBuffers buffers;
  int writes = 0;
  const auto write = [&](unsigned char* dst) noexcept {
    ++writes;
    std::memcpy(dst, "restyled", 8);
    return std::size_t{8};
  };
  {
    zmq::message_t msg;
    ASSERT_TRUE(buffers.take_written(msg, 600, write));
    EXPECT_EQ(msg.to_string(), "restyled");
    EXPECT_EQ(buffers.held(), 1u);
  }
  EXPECT_EQ(buffers.held(), 0u);
  zmq::message_t kept("kept", 4);
  EXPECT_FALSE(buffers.take_written(kept, SendBuffers::kBufferBytes + 1, write));
  EXPECT_EQ(kept.to_string(), "kept");
  EXPECT_EQ(writes, 1);
  EXPECT_EQ(buffers.taken(), 1u);
  EXPECT_EQ(buffers.declined(), 1u);
  EXPECT_EQ(buffers.held(), 0u);
}

TEST(SendBuffers, StepsOverHeldBuffersAndDeclinesWhenTheNextAreAllHeld) {
  SendBuffers buffers;
  std::vector<zmq::message_t> held(SendBuffers::kBuffers);
  std::vector<const void*> where;
  for (auto& m : held) {
    ASSERT_TRUE(buffers.take(m, 64));
    where.push_back(m.data());
  }
  EXPECT_EQ(buffers.held(), SendBuffers::kBuffers);
  for (std::size_t i = 1; i < where.size(); ++i) ASSERT_NE(where[i], where[i - 1]);

  // The cursor is back at the first buffer, and all of them are held.
  zmq::message_t extra;
  EXPECT_FALSE(buffers.take(extra, 64));
  EXPECT_EQ(extra.size(), 0u);

  // One given back a few places ahead of the cursor is found within the
  // probes; one further on than that is not.
  const std::size_t cursor = static_cast<std::size_t>(SendBuffers::kProbes);  // after one decline
  held[cursor + 2] = zmq::message_t();
  ASSERT_TRUE(buffers.take(extra, 64));
  EXPECT_EQ(extra.data(), where[cursor + 2]);
  held[cursor + 3 + SendBuffers::kProbes + 5] = zmq::message_t();
  zmq::message_t again;
  EXPECT_FALSE(buffers.take(again, 64));
  EXPECT_EQ(buffers.declined(), 2u);
}

// Through real sockets: every message arrives with the bytes it was sent
// with, although far more are sent than there are buffers and the I/O
// thread writes them out while the next ones are taken.
TEST(SendBuffers, NoBufferIsReusedWhileLibzmqStillReadsIt) {
  zmq::context_t ctx(1);
  zmq::socket_t push(ctx, zmq::socket_type::push), pull(ctx, zmq::socket_type::pull);
  push.set(zmq::sockopt::sndhwm, 100000);
  pull.set(zmq::sockopt::rcvhwm, 100000);
  pull.bind("tcp://127.0.0.1:*");
  push.connect(pull.get(zmq::sockopt::last_endpoint));

  SendBuffers buffers;
  constexpr std::uint32_t kMessages = 20000;
  std::uint32_t received = 0;
  const auto check = [&](const zmq::message_t& m) {
    ASSERT_EQ(m.size(), 300u);
    // A received message can start anywhere in libzmq's receive buffer.
    std::uint32_t words[75];
    std::memcpy(words, m.data(), sizeof words);
    for (int w = 0; w < 75; ++w)
      ASSERT_EQ(words[w], received * 75u + static_cast<std::uint32_t>(w)) << "message " << received;
    ++received;
  };
  zmq::message_t in;
  for (std::uint32_t i = 0; i < kMessages; ++i) {
    zmq::message_t out;
    if (!buffers.take(out, 300)) out = zmq::message_t(300);
    auto* words = static_cast<std::uint32_t*>(out.data());
    for (int w = 0; w < 75; ++w) words[w] = i * 75u + static_cast<std::uint32_t>(w);
    ASSERT_TRUE(push.send(out, zmq::send_flags::none));
    // Reading only now and then lets the sent ones pile up in libzmq.
    if (i % 997 == 0)
      while (pull.recv(in, zmq::recv_flags::dontwait)) check(in);
  }
  while (received < kMessages) {
    ASSERT_TRUE(pull.recv(in, zmq::recv_flags::none));
    check(in);
  }
  EXPECT_GT(buffers.taken(), SendBuffers::kBuffers) << "buffers were reused";
  std::printf("[ buffers ] %llu of %u messages in a buffer, %llu made their own\n",
              static_cast<unsigned long long>(buffers.taken()), kMessages,
              static_cast<unsigned long long>(buffers.declined()));
  push.close();
  pull.close();
  ctx.close();
  EXPECT_EQ(buffers.held(), 0u);
}

}  // namespace
}  // namespace restyle::daemon
