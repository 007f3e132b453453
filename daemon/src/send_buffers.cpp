// SPDX-License-Identifier: MIT
#include "restyle/daemon/send_buffers.hpp"

namespace restyle::daemon {

SendBuffers::SendBuffers()
    : storage_(new Buffer[kBuffers]), busy_(new std::atomic<std::uint8_t>[kBuffers]) {
  for (std::size_t i = 0; i < kBuffers; ++i) busy_[i].store(0, std::memory_order_relaxed);
}

void SendBuffers::give_back(void* /*data*/, void* hint) noexcept {
  // Release: libzmq's reads of the buffer happen before the daemon's next
  // writes to it.
  static_cast<std::atomic<std::uint8_t>*>(hint)->store(0, std::memory_order_release);
}

int SendBuffers::claim(std::size_t bytes) noexcept {
  if (bytes > kBufferBytes) {
    ++declined_;
    return -1;
  }
  for (int probe = 0; probe < kProbes; ++probe) {
    const std::size_t i = next_;
    next_ = next_ + 1 == kBuffers ? 0 : next_ + 1;
    std::atomic<std::uint8_t>& busy = busy_[i];
    if (busy.load(std::memory_order_acquire) != 0) continue;
    busy.store(1, std::memory_order_relaxed);
    return static_cast<int>(i);
  }
  ++declined_;
  return -1;
}

bool SendBuffers::wrap(zmq::message_t& msg, int i, std::size_t bytes) noexcept {
  std::atomic<std::uint8_t>& busy = busy_[static_cast<std::size_t>(i)];
  // Made in place. Made aside and swapped in, its 64 bytes were read back
  // straight after libzmq wrote them, and that read waited for every store
  // before it to reach the cache, the frame's and the reference count's
  // among them: 9 % of the daemon's thread under perf, on that one load
  // (docs/BENCHMARKS.md, stop 28).
  zmq_msg_t* const m = msg.handle();
  (void)zmq_msg_close(m);  // what it held goes (a buffer it held is given back)
  if (zmq_msg_init_data(m, storage_[static_cast<std::size_t>(i)].bytes, bytes,
                        &SendBuffers::give_back, &busy) != 0) {
    // libzmq's malloc of the reference count failed; it calls no free
    // function then, so the buffer is given back here.
    (void)zmq_msg_init(m);
    busy.store(0, std::memory_order_relaxed);
    ++declined_;
    return false;
  }
  ++taken_;
  return true;
}

bool SendBuffers::take(zmq::message_t& msg, std::size_t bytes) noexcept {
  const int i = claim(bytes);
  return i >= 0 && wrap(msg, i, bytes);
}

std::size_t SendBuffers::held() const noexcept {
  std::size_t n = 0;
  for (std::size_t i = 0; i < kBuffers; ++i) n += busy_[i].load(std::memory_order_acquire);
  return n;
}

}  // namespace restyle::daemon
