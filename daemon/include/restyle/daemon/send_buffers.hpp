// SPDX-License-Identifier: MIT
// Fixed buffers for the restyled frames the daemon hands libzmq, given back
// by libzmq's free callback once the last subscriber's copy is written out.
//
// A message of its own (zmq_msg_init_size) is a malloc on the daemon's
// thread and a free on libzmq's I/O thread: the thread that mallocs never
// finds a block in its own cache, and both take the heap's lock for every
// frame (malloc and _int_malloc were 11 % of the daemon's thread, _int_free
// and its neighbours 2 % more; docs/BENCHMARKS.md, stop 17). A buffer here
// costs libzmq only its 40-byte reference count, which glibc recycles
// without the lock most of the time.
//
// The buffers are taken in turn, round the ring, so the one under the cursor
// was handed out kBuffers frames ago and is nearly always back. One still
// held (a subscriber that stopped reading keeps up to its high-water mark of
// them) is stepped over; after kProbes held ones in a row, or for a frame
// larger than kBufferBytes, take() (or take_written()) says no and the
// caller makes a message of its own, as before. Only the daemon's thread
// takes; libzmq's threads give back. Buffers must outlive every message
// made from them: the context that sends them is destroyed first.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <zmq.hpp>

namespace restyle::daemon {

class SendBuffers {
 public:
  // 2 MB: one huge page where the heap is on them. Twice the default send
  // high-water mark: a subscriber reading along holds far fewer.
  static constexpr std::size_t kBufferBytes = 1024;
  static constexpr std::size_t kBuffers = 2048;
  static constexpr int kProbes = 8;

  SendBuffers();  // throws std::bad_alloc
  SendBuffers(const SendBuffers&) = delete;
  SendBuffers& operator=(const SendBuffers&) = delete;

  // Makes `msg` a message of `bytes` bytes in a free buffer (its contents
  // are the caller's to write) and returns true; returns false, `msg`
  // untouched, when the frame is larger than a buffer or the next kProbes
  // buffers are all held, and `msg` empty when libzmq could not allocate
  // its reference count. The message is made in place, in `msg` itself
  // (pass the one it will be sent from): what `msg` held is closed first (a
  // buffer it held is given back), except when declined.
  bool take(zmq::message_t& msg, std::size_t bytes) noexcept;

  // As take(), for a message whose size is known only once it is written:
  // `write(unsigned char* dst)` fills a free buffer with at most `bound`
  // bytes and returns how many; `msg` is then a message of that many. When
  // it returns false, `write` was not called or what it wrote is dropped.
  template <class Write>
  bool take_written(zmq::message_t& msg, std::size_t bound, Write&& write) noexcept {
    const int i = claim(bound);
    if (i < 0) return false;
    return wrap(msg, i, write(storage_[static_cast<std::size_t>(i)].bytes));
  }

  // Buffers handed out and not yet given back; counts taken, declined.
  std::size_t held() const noexcept;
  std::uint64_t taken() const noexcept { return taken_; }
  std::uint64_t declined() const noexcept { return declined_; }

 private:
  static void give_back(void* data, void* hint) noexcept;
  // A free buffer for `bytes` bytes, marked held, or -1 (counted declined).
  int claim(std::size_t bytes) noexcept;
  // Makes `msg` the message of buffer i's first `bytes` bytes, in place
  // (what `msg` held is closed first); false (`msg` empty, the buffer given
  // back, counted declined) when libzmq cannot.
  bool wrap(zmq::message_t& msg, int i, std::size_t bytes) noexcept;

  struct alignas(64) Buffer {
    unsigned char bytes[kBufferBytes];
  };
  std::unique_ptr<Buffer[]> storage_;
  // One byte a buffer, 64 to a cache line. While frames flow the line is
  // shared: libzmq's thread clears a flag in it soon after the flag was set,
  // while this thread sets the next ones, so the line moves between the
  // cores about once a frame. A line to each flag would end that for 128 KB
  // of flags; not measured.
  std::unique_ptr<std::atomic<std::uint8_t>[]> busy_;
  std::size_t next_ = 0;
  std::uint64_t taken_ = 0, declined_ = 0;
};

}  // namespace restyle::daemon
