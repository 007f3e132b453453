// SPDX-License-Identifier: MIT
#include "restyle/io/frame_wire.hpp"

#include <cstring>

namespace restyle::io {
namespace {

// Floats and fixed64 go to and from the wire with memcpy: the wire is
// little-endian.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "frame_wire assumes a little-endian host");
static_assert(sizeof(float) == 4, "float32 expected");

using Byte = unsigned char;

// protobuf refuses lengths this close to INT32_MAX (ReadSizeFallback, its
// 16 slop bytes), so the scanner does too.
constexpr std::uint64_t kMaxLength = 0x7fffffff - 16;

// Tags as they appear on the wire. Fields 16-22 take two bytes, the second
// always 0x01, so their first byte equals the tag value.
enum Tag : unsigned {
  kVersion = 1 << 3 | 0,
  kSubject = 2 << 3 | 2,
  kSkeletonId = 3 << 3 | 1,
  kFrameNumber = 4 << 3 | 0,
  kCaptureTime = 5 << 3 | 0,
  kTimecode = 6 << 3 | 2,
  kChannels = 7 << 3 | 2,
  kTimecodeRate = 8 << 3 | 0,
  kStyle = 16 << 3 | 2,
  kWeight = 17 << 3 | 5,
  kAction = 18 << 3 | 2,
  kPhase = 19 << 3 | 5,
  kLatency = 20 << 3 | 0,
  kStatus = 21 << 3 | 0,
  kPassReason = 22 << 3 | 0,
};

// A varint of at most 10 bytes; nullptr when cut off or longer. Bits past
// the 64th are dropped, as protobuf drops them.
inline const Byte* read_varint(const Byte* p, const Byte* end, std::uint64_t& v) noexcept {
  std::uint64_t r = 0;
  for (unsigned shift = 0; shift < 70 && p != end; shift += 7) {
    const std::uint64_t b = *p++;
    r |= (b & 0x7f) << shift;
    if (b < 0x80) {
      v = r;
      return p;
    }
  }
  return nullptr;
}

// A length-delimited field's payload. protobuf reads the length as at most
// 5 bytes, so a longer (overlong) encoding is refused here too.
inline const Byte* read_bytes(const Byte* p, const Byte* end, const Byte*& data,
                              std::size_t& size) noexcept {
  std::uint64_t n = 0;
  const Byte* q = read_varint(p, end, n);
  if (!q || q - p > 5 || n > kMaxLength || n > static_cast<std::uint64_t>(end - q)) return nullptr;
  data = q;
  size = static_cast<std::size_t>(n);
  return q + n;
}

// True when every byte is < 0x80, eight at a time.
inline bool ascii(const Byte* p, std::size_t n) noexcept {
  std::uint64_t high = 0;
  for (; n >= 8; p += 8, n -= 8) {
    std::uint64_t w;
    std::memcpy(&w, p, 8);
    high |= w;
  }
  for (; n > 0; ++p, --n) high |= *p;
  return (high & 0x8080808080808080ull) == 0;
}

inline const Byte* read_string(const Byte* p, const Byte* end, std::string_view& s) noexcept {
  const Byte* data = nullptr;
  std::size_t size = 0;
  p = read_bytes(p, end, data, size);
  if (!p || !ascii(data, size)) return nullptr;
  s = {reinterpret_cast<const char*>(data), size};
  return p;
}

inline const Byte* skip_fixed(const Byte* p, const Byte* end, std::size_t n) noexcept {
  return static_cast<std::size_t>(end - p) < n ? nullptr : p + n;
}

// --- encoding ---------------------------------------------------------------

inline std::size_t varint_size(std::uint64_t v) noexcept {
  // ceil(significant bits / 7), 1 for zero.
  const unsigned bits = 64 - static_cast<unsigned>(__builtin_clzll(v | 1));
  return (bits + 6) / 7;
}

// Enums are written as int32 varints: a negative value takes 10 bytes.
inline std::uint64_t enum_bits(int v) noexcept {
  return static_cast<std::uint64_t>(static_cast<std::int64_t>(v));
}

inline std::uint32_t float_bits(float v) noexcept {
  std::uint32_t b;
  std::memcpy(&b, &v, 4);
  return b;
}

inline std::size_t channel_bytes(const FrameOut& f) noexcept {
  return f.channel_count > 0 ? 4 * static_cast<std::size_t>(f.channel_count) : 0;
}

inline Byte* put_varint(Byte* p, std::uint64_t v) noexcept {
  while (v >= 0x80) {
    *p++ = static_cast<Byte>(v | 0x80);
    v >>= 7;
  }
  *p++ = static_cast<Byte>(v);
  return p;
}

inline Byte* put_tag(Byte* p, unsigned tag) noexcept {
  *p++ = static_cast<Byte>(tag);
  if (tag >= 0x80) *p++ = 0x01;
  return p;
}

inline Byte* put_bytes(Byte* p, unsigned tag, const void* data, std::size_t size) noexcept {
  p = put_varint(put_tag(p, tag), size);
  if (size > 0) std::memcpy(p, data, size);
  return p + size;
}

inline Byte* put_fixed32(Byte* p, unsigned tag, std::uint32_t v) noexcept {
  p = put_tag(p, tag);
  std::memcpy(p, &v, 4);
  return p + 4;
}

}  // namespace

bool scan_frame(std::string_view bytes, FrameView& out) noexcept {
  if (bytes.size() > 0x7fffffff) return false;  // ParseFromArray takes an int
  const Byte* p = reinterpret_cast<const Byte*>(bytes.data());
  const Byte* const end = p + bytes.size();
  out = FrameView{};
  std::uint32_t seen = 0;  // bit n: field n was read
  std::uint64_t v = 0;
  std::string_view ignored;
  while (p != end) {
    const unsigned tag = *p++;
    if (tag >= 0x80) {
      // The only two-byte tags accepted: fields 16-31, second byte 0x01.
      if (p == end || *p != 0x01) return false;
      ++p;
    }
    const std::uint32_t bit = 1u << (tag >> 3);
    if (seen & bit) return false;
    seen |= bit;
    switch (tag) {
      case kVersion:
      case kLatency:
      case kStatus:
      case kPassReason:
        p = read_varint(p, end, v);
        break;
      case kSubject:
      case kStyle:
      case kAction:
        p = read_string(p, end, ignored);
        break;
      case kWeight:
      case kPhase:
        p = skip_fixed(p, end, 4);
        break;
      case kSkeletonId:
        p = skip_fixed(p, end, 8);
        if (p) std::memcpy(&out.skeleton_id, p - 8, 8);
        break;
      case kFrameNumber:
        p = read_varint(p, end, out.frame_number);
        break;
      case kCaptureTime:
        p = read_varint(p, end, v);
        out.capture_time_us = static_cast<std::int64_t>(v);
        break;
      case kTimecode:
        p = read_string(p, end, out.timecode);
        break;
      case kChannels: {
        const Byte* data = nullptr;
        std::size_t size = 0;
        p = read_bytes(p, end, data, size);
        if (size % 4 != 0) return false;
        out.channels = data;
        out.channel_count = static_cast<int>(size / 4);
        break;
      }
      case kTimecodeRate:
        p = read_varint(p, end, v);
        out.timecode_rate = static_cast<std::uint32_t>(v);  // protobuf truncates too
        break;
      default:
        return false;
    }
    if (!p) return false;
  }
  return true;
}

std::size_t encoded_frame_size(const FrameOut& f) noexcept {
  const auto str = [](std::size_t tag_bytes, std::string_view s) {
    return s.empty() ? 0 : tag_bytes + varint_size(s.size()) + s.size();
  };
  std::size_t n = 0;
  if (f.version != 0) n += 1 + varint_size(f.version);
  n += str(1, f.subject);
  if (f.skeleton_id != 0) n += 1 + 8;
  if (f.frame_number != 0) n += 1 + varint_size(f.frame_number);
  if (f.capture_time_us != 0) n += 1 + varint_size(static_cast<std::uint64_t>(f.capture_time_us));
  n += str(1, f.timecode);
  if (const std::size_t c = channel_bytes(f); c > 0) n += 1 + varint_size(c) + c;
  if (f.timecode_rate != 0) n += 1 + varint_size(f.timecode_rate);
  n += str(2, f.style);
  if (float_bits(f.weight) != 0) n += 2 + 4;
  n += str(2, f.action);
  if (float_bits(f.phase) != 0) n += 2 + 4;
  if (f.processing_latency_us != 0) n += 2 + varint_size(f.processing_latency_us);
  if (f.status != 0) n += 2 + varint_size(enum_bits(f.status));
  if (f.pass_reason != 0) n += 2 + varint_size(enum_bits(f.pass_reason));
  return n;
}

std::size_t encoded_frame_bound(const FrameOut& f) noexcept {
  // The fields other than the strings' and the channels' bytes take 143 at
  // most: a tag (1 byte below field 16, 2 from it) and a 10-byte varint or
  // the fixed width for each, 5 for the 32-bit ones, 10 for an enum (a
  // negative one is sign-extended), 10 for each length.
  static_assert(kFrameBoundSlack >= 143);
  return kFrameBoundSlack + f.subject.size() + f.timecode.size() + f.style.size() +
         f.action.size() + channel_bytes(f);
}

unsigned char* encode_frame(const FrameOut& f, unsigned char* dst) noexcept {
  Byte* p = dst;
  const auto str = [&p](unsigned tag, std::string_view s) {
    if (!s.empty()) p = put_bytes(p, tag, s.data(), s.size());
  };
  if (f.version != 0) p = put_varint(put_tag(p, kVersion), f.version);
  str(kSubject, f.subject);
  if (f.skeleton_id != 0) {
    p = put_tag(p, kSkeletonId);
    std::memcpy(p, &f.skeleton_id, 8);
    p += 8;
  }
  if (f.frame_number != 0) p = put_varint(put_tag(p, kFrameNumber), f.frame_number);
  if (f.capture_time_us != 0)
    p = put_varint(put_tag(p, kCaptureTime), static_cast<std::uint64_t>(f.capture_time_us));
  str(kTimecode, f.timecode);
  if (const std::size_t c = channel_bytes(f); c > 0) p = put_bytes(p, kChannels, f.channels, c);
  if (f.timecode_rate != 0) p = put_varint(put_tag(p, kTimecodeRate), f.timecode_rate);
  str(kStyle, f.style);
  if (float_bits(f.weight) != 0) p = put_fixed32(p, kWeight, float_bits(f.weight));
  str(kAction, f.action);
  if (float_bits(f.phase) != 0) p = put_fixed32(p, kPhase, float_bits(f.phase));
  if (f.processing_latency_us != 0) p = put_varint(put_tag(p, kLatency), f.processing_latency_us);
  if (f.status != 0) p = put_varint(put_tag(p, kStatus), enum_bits(f.status));
  if (f.pass_reason != 0) p = put_varint(put_tag(p, kPassReason), enum_bits(f.pass_reason));
  return p;
}

}  // namespace restyle::io
