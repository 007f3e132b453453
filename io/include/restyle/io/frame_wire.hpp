// SPDX-License-Identifier: MIT
// A small, exact wire codec for the hot message restyle.v1.Frame
// (proto/restyle/stream.proto): restyled's per-frame decode and encode
// without protobuf's generic machinery (issue 5). The scanner accepts only
// the plain form protobuf itself writes and says false for everything else,
// so the caller falls back to v1::Frame::ParseFromArray; the encoder writes
// exactly the bytes SerializeToString gives. Nothing here allocates, throws
// or calls through a virtual function.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace restyle::io {

// The input fields of a Frame the daemon reads, found in place in the wire
// bytes: `timecode` and `channels` point into the scanned buffer and live as
// long as it does.
struct FrameView {
  std::uint64_t skeleton_id = 0;
  std::uint64_t frame_number = 0;
  std::int64_t capture_time_us = 0;
  std::string_view timecode;
  std::uint32_t timecode_rate = 0;
  // channel_count little-endian float32s, unaligned: memcpy them out.
  const unsigned char* channels = nullptr;
  int channel_count = 0;
};

// True when `bytes` are a Frame in the plain form protobuf writes: every
// field at most once, in any order; fields 1 (version), 2 (subject) and
// 16-22 (the output fields) checked for form but their values ignored (the
// daemon overwrites them); channels (7) packed in one run whose length is a
// multiple of 4; strings (2, 6, 16, 18) ASCII only, so valid UTF-8 without a
// full check. False for anything else: an unknown field number, a wire type
// that does not match its field, a field seen twice, unpacked or split
// channels, truncation, a varint over 10 bytes, an overlong tag or length, a
// length past the end or over INT32_MAX, a non-ASCII string, a group.
// False is always safe (protobuf then decides); true is never wrong: the
// bytes then parse with protobuf to the same field values. Reads only inside
// `bytes`. On true `out` is rewritten in full (absent fields 0 / empty); on
// false it is left in an unspecified state. Does not allocate.
bool scan_frame(std::string_view bytes, FrameView& out) noexcept;

// Everything the daemon writes in an output Frame. Strings and channels are
// borrowed for the encode call only.
struct FrameOut {
  std::uint32_t version = 0;
  std::string_view subject;
  std::uint64_t skeleton_id = 0;
  std::uint64_t frame_number = 0;
  std::int64_t capture_time_us = 0;
  std::string_view timecode;
  const float* channels = nullptr;
  int channel_count = 0;  // <= 0: no channels
  std::uint32_t timecode_rate = 0;
  std::string_view style;
  float weight = 0;
  std::string_view action;
  float phase = 0;
  std::uint32_t processing_latency_us = 0;
  int status = 0;       // a v1::FrameStatus value
  int pass_reason = 0;  // a v1::PassReason value
};

// The byte count protobuf's SerializeToString gives for the equivalent
// v1::Frame (proto3: zero scalars and empty strings are left out, floats only
// when their bit pattern is 0, so -0.0f is written).
std::size_t encoded_frame_size(const FrameOut& f) noexcept;

// At least encoded_frame_size(f), and at most kFrameBoundSlack more: the
// strings, the channels and every other field at its longest. A few
// instructions where the exact count takes a varint's length for each
// field: for writing into a buffer known to be large enough.
inline constexpr std::size_t kFrameBoundSlack = 160;
std::size_t encoded_frame_bound(const FrameOut& f) noexcept;

// Writes exactly those bytes (fields in number order) at `dst`, which must
// have room for encoded_frame_size(f); returns the end of what it wrote.
unsigned char* encode_frame(const FrameOut& f, unsigned char* dst) noexcept;

}  // namespace restyle::io
