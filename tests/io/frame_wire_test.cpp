// SPDX-License-Identifier: MIT
// The Frame wire codec against protobuf itself: encode_frame must give
// SerializeAsString's bytes, scan_frame must read what protobuf writes, and
// whenever scan_frame says true on any bytes (prefixes, mutations,
// hand-made cases) protobuf must parse them to the same values.
#include "restyle/io/frame_wire.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "restyle/stream.pb.h"
#include "support/alloc_counter.hpp"

namespace restyle::io {
namespace {

// ---------------------------------------------------------------------------
// Random values, zero and the edges included.

std::uint64_t random_u64(std::mt19937& g) {
  std::uniform_int_distribution<std::uint64_t> any;
  switch (g() % 7) {
    case 0:
      return 0;
    case 1:
      return 1 + g() % 127;
    case 2:
      return g() % (1u << 14);
    case 3:
      return g();
    case 4:
      return std::numeric_limits<std::uint64_t>::max();
    case 5:
      return std::uint64_t{1} << (g() % 64);
    default:
      return any(g);
  }
}

std::uint32_t random_u32(std::mt19937& g) {
  switch (g() % 5) {
    case 0:
      return 0;
    case 1:
      return 1 + g() % 127;
    case 2:
      return std::numeric_limits<std::uint32_t>::max();
    default:
      return static_cast<std::uint32_t>(g());
  }
}

std::int64_t random_i64(std::mt19937& g) {
  switch (g() % 7) {
    case 0:
      return 0;
    case 1:
      return 1'700'000'000'000'000 + static_cast<std::int64_t>(g());
    case 2:
      return -static_cast<std::int64_t>(1 + g() % 1000);
    case 3:
      return std::numeric_limits<std::int64_t>::min();
    case 4:
      return std::numeric_limits<std::int64_t>::max();
    default:
      return static_cast<std::int64_t>(random_u64(g));
  }
}

float from_bits(std::uint32_t b) {
  float f;
  std::memcpy(&f, &b, 4);
  return f;
}

float random_float(std::mt19937& g) {
  switch (g() % 9) {
    case 0:
      return 0.0f;
    case 1:
      return -0.0f;
    case 2:
      return std::numeric_limits<float>::quiet_NaN();
    case 3:
      return from_bits(0x7f800000u | (1 + g() % 0x7fffff));  // NaN with a payload
    case 4:
      return from_bits(1 + g() % 0x7fffff);  // subnormal
    case 5:
      return g() % 2 ? std::numeric_limits<float>::infinity()
                     : -std::numeric_limits<float>::infinity();
    case 6:
      return from_bits(static_cast<std::uint32_t>(g()));
    default:
      return std::uniform_real_distribution<float>(-360.0f, 360.0f)(g);
  }
}

int random_enum(std::mt19937& g) {
  switch (g() % 6) {
    case 0:
      return 0;
    case 1:
      return -1 - static_cast<int>(g() % 100);
    case 2:
      return std::numeric_limits<int>::max();
    case 3:
      return std::numeric_limits<int>::min();
    default:
      return static_cast<int>(g() % 10);
  }
}

// ASCII, NUL and DEL included (valid UTF-8, so protobuf writes it silently).
std::string random_string(std::mt19937& g) {
  std::size_t n = 0;
  switch (g() % 4) {
    case 0:
      break;
    case 1:
      n = 1 + g() % 16;
      break;
    case 2:
      n = g() % 301;
      break;
    default:
      n = 120 + g() % 20;  // around the 1- to 2-byte length boundary
  }
  std::string s(n, ' ');
  for (char& c : s) c = static_cast<char>(g() % 0x80);
  return s;
}

constexpr int kChannelCounts[] = {0, 1, 31, 32, 33, 200, 5000};

int random_channel_count(std::mt19937& g, int i) {
  const int n = static_cast<int>(std::size(kChannelCounts));
  return i % (n + 1) < n ? kChannelCounts[i % (n + 1)] : static_cast<int>(g() % 300);
}

std::vector<float> random_channels(std::mt19937& g, int n) {
  std::vector<float> v(static_cast<std::size_t>(n));
  for (float& x : v) x = random_float(g);
  return v;
}

// ---------------------------------------------------------------------------
// FrameOut and its v1::Frame twin.

// A FrameOut's scalars and the storage of its strings and channels. The
// views are made by frame(), so an OutCase can be moved (a short string's
// bytes move with it).
struct OutCase {
  std::string subject, timecode, style, action;
  std::vector<float> channels;
  FrameOut f;  // scalars only

  FrameOut frame() const {
    FrameOut r = f;
    r.subject = subject;
    r.timecode = timecode;
    r.style = style;
    r.action = action;
    r.channels = channels.data();
    r.channel_count = static_cast<int>(channels.size());
    return r;
  }
};

OutCase random_out(std::mt19937& g, int i) {
  OutCase c;
  c.subject = random_string(g);
  c.timecode = random_string(g);
  c.style = random_string(g);
  c.action = random_string(g);
  c.channels = random_channels(g, random_channel_count(g, i));
  FrameOut& f = c.f;
  f.version = random_u32(g);
  f.skeleton_id = random_u64(g);
  f.frame_number = random_u64(g);
  f.capture_time_us = random_i64(g);
  f.timecode_rate = random_u32(g);
  f.weight = random_float(g);
  f.phase = random_float(g);
  f.processing_latency_us = random_u32(g);
  f.status = random_enum(g);
  f.pass_reason = random_enum(g);
  return c;
}

v1::Frame to_message(const FrameOut& f) {
  v1::Frame m;
  m.set_version(f.version);
  m.set_subject(std::string(f.subject));
  m.set_skeleton_id(f.skeleton_id);
  m.set_frame_number(f.frame_number);
  m.set_capture_time_us(f.capture_time_us);
  m.set_timecode(std::string(f.timecode));
  for (int c = 0; c < f.channel_count; ++c) m.add_channels(f.channels[c]);
  m.set_timecode_rate(f.timecode_rate);
  m.set_style(std::string(f.style));
  m.set_weight(f.weight);
  m.set_action(std::string(f.action));
  m.set_phase(f.phase);
  m.set_processing_latency_us(f.processing_latency_us);
  m.set_status(static_cast<v1::FrameStatus>(f.status));
  m.set_pass_reason(static_cast<v1::PassReason>(f.pass_reason));
  return m;
}

std::string encode(const FrameOut& f) {
  std::string s(encoded_frame_size(f), '\0');
  unsigned char* dst = reinterpret_cast<unsigned char*>(s.data());
  const unsigned char* end = encode_frame(f, dst);
  if (end != dst + s.size()) ADD_FAILURE() << "encode_frame wrote " << (end - dst) << " bytes";
  return s;
}

std::string hex(std::string_view s) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < s.size() && i < 200; ++i) {
    const auto b = static_cast<unsigned char>(s[i]);
    out += digits[b >> 4];
    out += digits[b & 15];
    out += ' ';
  }
  return s.size() > 200 ? out + "..." : out;
}

// ---------------------------------------------------------------------------
// Encoding.

TEST(FrameWireEncode, MatchesProtobufOnRandomFrames) {
  std::mt19937 g(20261212);
  constexpr int kCases = 6000;
  for (int i = 0; i < kCases; ++i) {
    const OutCase c = random_out(g, i);
    const FrameOut f = c.frame();
    const std::string expected = to_message(f).SerializeAsString();
    const std::size_t size = encoded_frame_size(f);
    ASSERT_EQ(size, expected.size()) << "case " << i;
    // A guard after the end: encode_frame writes exactly `size` bytes.
    std::vector<unsigned char> buffer(size + 16, 0xa5);
    const unsigned char* end = encode_frame(f, buffer.data());
    ASSERT_EQ(static_cast<std::size_t>(end - buffer.data()), size) << "case " << i;
    ASSERT_EQ(std::string(reinterpret_cast<const char*>(buffer.data()), size), expected)
        << "case " << i << "\n ours: " << hex({reinterpret_cast<const char*>(buffer.data()), size})
        << "\n protobuf: " << hex(expected);
    for (std::size_t k = size; k < buffer.size(); ++k) ASSERT_EQ(buffer[k], 0xa5) << "case " << i;
  }
}

// The bound the daemon sizes its buffer by: never under the size, never more
// than its slack over it, on random frames and on every field at its longest
// (the largest varints, negative enums, long strings).
TEST(FrameWireEncode, TheBoundIsAtLeastTheSizeAndAtMostItsSlackMore) {
  std::mt19937 g(20261222);
  std::size_t tightest = kFrameBoundSlack;
  for (int i = 0; i < 6000; ++i) {
    const OutCase c = random_out(g, i);
    const FrameOut f = c.frame();
    const std::size_t size = encoded_frame_size(f), bound = encoded_frame_bound(f);
    ASSERT_GE(bound, size) << "case " << i;
    ASSERT_LE(bound - size, kFrameBoundSlack) << "case " << i;
    tightest = std::min(tightest, bound - size);
  }
  // Strings and channels long enough for 2-, 3- and 4-byte length varints.
  for (const std::size_t length : {std::size_t{300}, std::size_t{1} << 14, std::size_t{1} << 21}) {
    OutCase c;
    c.subject = c.timecode = c.style = c.action = std::string(length, 'x');
    c.channels.assign(length / 4 + 70, -0.0f);
    c.f.version = UINT32_MAX;
    c.f.skeleton_id = UINT64_MAX;
    c.f.frame_number = UINT64_MAX;
    c.f.capture_time_us = INT64_MIN;
    c.f.timecode_rate = UINT32_MAX;
    c.f.weight = -0.0f;
    c.f.phase = -1.0f;
    c.f.processing_latency_us = UINT32_MAX;
    c.f.status = -1;
    c.f.pass_reason = INT32_MIN;
    const FrameOut f = c.frame();
    const std::size_t size = encoded_frame_size(f), bound = encoded_frame_bound(f);
    EXPECT_EQ(size, to_message(f).SerializeAsString().size()) << length;
    EXPECT_GE(bound, size) << length;
    EXPECT_LE(bound - size, kFrameBoundSlack) << length;
    std::printf("[ bound ] every field at its longest, strings of %zu: %zu bytes, bound %zu\n",
                length, size, bound);
  }
  std::printf("[ bound ] random frames: the bound at least %zu over\n", tightest);
}

TEST(FrameWireEncode, WritesOnlyNonZeroFieldsLikeProtobuf) {
  FrameOut f;
  EXPECT_EQ(encoded_frame_size(f), 0u);
  EXPECT_EQ(encode(f), "");
  // -0.0f is written (its bits are not 0), 0.0f is not.
  f.weight = -0.0f;
  f.phase = 0.0f;
  EXPECT_EQ(encode(f), to_message(f).SerializeAsString());
  EXPECT_EQ(encode(f).size(), 6u);
  // A negative capture time and enum take 10-byte varints.
  f = FrameOut{};
  f.capture_time_us = -1;
  f.status = -1;
  EXPECT_EQ(encode(f), to_message(f).SerializeAsString());
  EXPECT_EQ(encode(f).size(), 1u + 10u + 2u + 10u);
  // A negative channel count is no channels.
  f = FrameOut{};
  const float x = 1.0f;
  f.channels = &x;
  f.channel_count = -3;
  EXPECT_EQ(encode(f), "");
}

// ---------------------------------------------------------------------------
// Scanning.

v1::Frame random_input(std::mt19937& g, int i, bool with_output) {
  OutCase c = random_out(g, i);
  if (!with_output) {
    c.style.clear();
    c.f.weight = 0;
    c.action.clear();
    c.f.phase = 0;
    c.f.processing_latency_us = 0;
    c.f.status = 0;
    c.f.pass_reason = 0;
  }
  return to_message(c.frame());
}

// The FrameView fields equal the message's; channels bit for bit.
::testing::AssertionResult view_equals(const FrameView& v, const v1::Frame& m) {
  if (v.skeleton_id != m.skeleton_id()) return ::testing::AssertionFailure() << "skeleton_id";
  if (v.frame_number != m.frame_number()) return ::testing::AssertionFailure() << "frame_number";
  if (v.capture_time_us != m.capture_time_us())
    return ::testing::AssertionFailure() << "capture_time_us";
  if (v.timecode != m.timecode()) return ::testing::AssertionFailure() << "timecode";
  if (v.timecode_rate != m.timecode_rate()) return ::testing::AssertionFailure() << "timecode_rate";
  if (v.channel_count != m.channels_size())
    return ::testing::AssertionFailure()
           << "channel_count " << v.channel_count << " != " << m.channels_size();
  if (v.channel_count > 0 &&
      std::memcmp(v.channels, m.channels().data(), 4 * static_cast<std::size_t>(v.channel_count)))
    return ::testing::AssertionFailure() << "channels";
  return ::testing::AssertionSuccess();
}

// The view re-encoded with the message's version, subject and output fields.
FrameOut out_of(const FrameView& v, const v1::Frame& m, std::vector<float>& channels) {
  channels.resize(static_cast<std::size_t>(v.channel_count));
  if (v.channel_count > 0) std::memcpy(channels.data(), v.channels, 4 * channels.size());
  FrameOut f;
  f.version = m.version();
  f.subject = m.subject();
  f.skeleton_id = v.skeleton_id;
  f.frame_number = v.frame_number;
  f.capture_time_us = v.capture_time_us;
  f.timecode = v.timecode;
  f.channels = channels.data();
  f.channel_count = v.channel_count;
  f.timecode_rate = v.timecode_rate;
  f.style = m.style();
  f.weight = m.weight();
  f.action = m.action();
  f.phase = m.phase();
  f.processing_latency_us = m.processing_latency_us();
  f.status = m.status();
  f.pass_reason = m.pass_reason();
  return f;
}

// The differential property: when scan_frame says true, protobuf parses the
// same bytes to the same values, and the view re-encodes to protobuf's own
// serialisation of that message. Returns whether scan_frame accepted.
bool check_differential(std::string_view bytes, const char* what) {
  FrameView v;
  if (!scan_frame(bytes, v)) return false;
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
  // Views point inside the scanned bytes.
  if (v.channel_count > 0) {
    EXPECT_TRUE(v.channels >= b && v.channels + 4 * v.channel_count <= b + bytes.size()) << what;
  }
  if (!v.timecode.empty()) {
    EXPECT_TRUE(v.timecode.data() >= bytes.data() &&
                v.timecode.data() + v.timecode.size() <= bytes.data() + bytes.size())
        << what;
  }
  v1::Frame m;
  if (!m.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) {
    ADD_FAILURE() << what << ": scan_frame accepted bytes protobuf refuses: " << hex(bytes);
    return true;
  }
  EXPECT_TRUE(view_equals(v, m)) << what << ": " << hex(bytes);
  EXPECT_EQ(m.GetReflection()->GetUnknownFields(m).field_count(), 0) << what << ": " << hex(bytes);
  std::vector<float> channels;
  EXPECT_EQ(encode(out_of(v, m, channels)), m.SerializeAsString()) << what << ": " << hex(bytes);
  return true;
}

TEST(FrameWireScan, ReadsEveryFrameProtobufWrites) {
  std::mt19937 g(7);
  constexpr int kCases = 6000;
  for (int i = 0; i < kCases; ++i) {
    const v1::Frame m = random_input(g, i, i % 2 == 1);
    const std::string bytes = m.SerializeAsString();
    FrameView v;
    v.frame_number = 99;  // rewritten even when absent
    ASSERT_TRUE(scan_frame(bytes, v)) << "case " << i << ": " << hex(bytes);
    ASSERT_TRUE(view_equals(v, m)) << "case " << i << ": " << hex(bytes);
    ASSERT_TRUE(check_differential(bytes, "protobuf's encoding"));
  }
}

TEST(FrameWireScan, EmptyBytesAreAnEmptyFrame) {
  FrameView v;
  v.skeleton_id = 5;
  v.channel_count = 3;
  v.timecode = "x";
  ASSERT_TRUE(scan_frame({}, v));
  EXPECT_TRUE(view_equals(v, v1::Frame{}));
  EXPECT_TRUE(v.timecode.empty());
}

// Every set field of `m` serialised on its own.
std::vector<std::string> field_parts(const v1::Frame& m) {
  const auto* r = m.GetReflection();
  std::vector<const google::protobuf::FieldDescriptor*> set;
  r->ListFields(m, &set);
  std::vector<std::string> parts;
  for (const auto* field : set) {
    v1::Frame one = m;
    for (const auto* other : set)
      if (other != field) r->ClearField(&one, other);
    parts.push_back(one.SerializeAsString());
  }
  return parts;
}

// The fields concatenated in a random order.
std::string shuffled_fields(const v1::Frame& m, std::mt19937& g) {
  std::vector<std::string> parts = field_parts(m);
  std::shuffle(parts.begin(), parts.end(), g);
  std::string out;
  for (const auto& p : parts) out += p;
  return out;
}

TEST(FrameWireScan, ReadsFieldsInAnyOrder) {
  std::mt19937 g(11);
  for (int i = 0; i < 2000; ++i) {
    const v1::Frame m = random_input(g, i, i % 3 == 0);
    const std::string bytes = shuffled_fields(m, g);
    FrameView v;
    ASSERT_TRUE(scan_frame(bytes, v)) << "case " << i << ": " << hex(bytes);
    ASSERT_TRUE(view_equals(v, m)) << "case " << i;
    ASSERT_TRUE(check_differential(bytes, "shuffled fields"));
  }
}

// ---------------------------------------------------------------------------
// The differential property on damaged bytes.

// Small valid frames (channel counts up to 200) to damage.
std::vector<std::string> base_encodings(std::mt19937& g) {
  std::vector<std::string> out;
  for (int i = 0; i < 12; ++i) {
    v1::Frame m = random_input(g, i % 6, i % 2 == 0);  // channel counts 0..200
    if (i == 0) {
      // A typical frame: everything set, small values.
      m.set_version(1);
      m.set_subject("performer-0001");
      m.set_skeleton_id(0x0123456789abcdefull);
      m.set_frame_number(123456);
      m.set_capture_time_us(1'700'000'000'000'000);
      m.set_timecode("10:02:13;07.1");
      m.set_timecode_rate(30);
    }
    out.push_back(i % 3 == 2 ? shuffled_fields(m, g) : m.SerializeAsString());
  }
  return out;
}

TEST(FrameWireScan, EveryPrefixAgreesWithProtobuf) {
  std::mt19937 g(3);
  int accepted = 0, checked = 0;
  for (const std::string& bytes : base_encodings(g)) {
    for (std::size_t n = 0; n <= bytes.size(); ++n) {
      accepted += check_differential(std::string_view(bytes).substr(0, n), "prefix") ? 1 : 0;
      ++checked;
    }
    if (HasFailure()) return;
  }
  // Prefixes that end on a field boundary are valid frames.
  EXPECT_GT(accepted, 12);
  RecordProperty("prefixes", checked);
}

std::string random_bytes(std::mt19937& g, std::size_t n) {
  std::string s(n, '\0');
  for (char& c : s) c = static_cast<char>(g());
  return s;
}

// One field of `m` encoded on its own, picked at random among those set.
std::string one_field(const v1::Frame& m, std::mt19937& g) {
  const std::vector<std::string> parts = field_parts(m);
  return parts.empty() ? std::string("\x20\x01", 2) : parts[g() % parts.size()];
}

// Channels as unpacked fixed32 fields (tag 7, wire type 5).
std::string unpacked_channels(int n) {
  std::string s;
  for (int i = 0; i < n; ++i) {
    s += '\x3d';
    const float x = 0.5f * static_cast<float>(i);
    s.append(reinterpret_cast<const char*>(&x), 4);
  }
  return s;
}

std::string mutate(const std::string& in, const v1::Frame& m, std::mt19937& g) {
  std::string s = in;
  const int ops = 1 + static_cast<int>(g() % 3);
  for (int k = 0; k < ops; ++k) {
    const std::size_t at = s.empty() ? 0 : g() % (s.size() + 1);
    switch (g() % 11) {
      case 0:  // flip a bit
        if (!s.empty()) s[at % s.size()] ^= static_cast<char>(1 << (g() % 8));
        break;
      case 1:  // overwrite a byte
        if (!s.empty()) s[at % s.size()] = static_cast<char>(g());
        break;
      case 2:  // insert bytes
        s.insert(at, random_bytes(g, 1 + g() % 4));
        break;
      case 3:  // delete bytes
        s.erase(at, 1 + g() % 8);
        break;
      case 4:  // duplicate a field, at the end or the start
        s = g() % 2 ? s + one_field(m, g) : one_field(m, g) + s;
        break;
      case 5: {  // an unknown field: number 9..15 or 23..40, any wire type
        const unsigned field = g() % 2 ? 9 + g() % 7 : 23 + g() % 18;
        const unsigned wire = g() % 6;
        std::string tag;
        unsigned t = field << 3 | wire;
        while (t >= 0x80) {
          tag += static_cast<char>(t | 0x80);
          t >>= 7;
        }
        tag += static_cast<char>(t);
        s += tag + random_bytes(g, g() % 9);
        break;
      }
      case 6:  // unpacked channels
        s += unpacked_channels(1 + static_cast<int>(g() % 4));
        break;
      case 7: {  // a second packed run of channels
        v1::Frame c;
        c.add_channels(1.5f);
        s += c.SerializeAsString();
        break;
      }
      case 8: {  // non-ASCII (valid UTF-8) in one string field, re-encoded by protobuf
        v1::Frame c = m;
        const std::string text = "caf\xc3\xa9";
        switch (g() % 4) {
          case 0:
            c.set_subject(text);
            break;
          case 1:
            c.set_timecode(text);
            break;
          case 2:
            c.set_style(text);
            break;
          default:
            c.set_action(text);
        }
        s = c.SerializeAsString();
        break;
      }
      case 9:  // a byte with the high bit set
        if (!s.empty()) s[at % s.size()] |= static_cast<char>(0x80);
        break;
      default:  // cut the end off
        s.resize(at);
    }
  }
  return s;
}

TEST(FrameWireScan, MutatedBytesAgreeWithProtobuf) {
  std::mt19937 g(5);
  std::vector<v1::Frame> messages;
  for (int i = 0; i < 8; ++i) messages.push_back(random_input(g, i % 6, i % 2 == 0));
  constexpr int kCases = 30000;
  int accepted = 0;
  for (int i = 0; i < kCases; ++i) {
    const v1::Frame& m = messages[static_cast<std::size_t>(i) % messages.size()];
    const std::string base = i % 4 == 3 ? shuffled_fields(m, g) : m.SerializeAsString();
    accepted += check_differential(mutate(base, m, g), "mutation") ? 1 : 0;
    if (HasFailure()) return;
  }
  // Enough of both verdicts that the property was exercised.
  EXPECT_GT(accepted, kCases / 20);
  EXPECT_LT(accepted, kCases - kCases / 20);
  RecordProperty("accepted", accepted);
}

TEST(FrameWireScan, TenByteVarintsReadAsProtobufReadsThem) {
  // 10-byte varints whose last byte carries bits past the 64th (dropped), and
  // a uint32 field given a 64-bit value (truncated), as protobuf does.
  std::string s;
  s += '\x20';
  s += std::string(9, '\xff') + '\x7f';  // frame_number
  s += '\x28';
  s += std::string(9, '\x80') + '\x01';  // capture_time_us = INT64_MIN
  s += '\x40';
  s += std::string(9, '\xfe') + '\x7e';  // timecode_rate: low 32 bits
  s += "\xa8\x01";
  s += std::string(9, '\xff') + '\x01';  // status = -1
  ASSERT_TRUE(check_differential(s, "ten-byte varints"));
  FrameView v;
  ASSERT_TRUE(scan_frame(s, v));
  EXPECT_EQ(v.frame_number, std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(v.capture_time_us, std::numeric_limits<std::int64_t>::min());
}

// ---------------------------------------------------------------------------
// Each rejection named in the API, one small case each: a valid frame plus
// bytes appended by hand. Where protobuf accepts the bytes, the test says so,
// to show scan_frame refuses a real Frame only for the fallback's sake.

std::string valid_frame() {
  v1::Frame m;
  m.set_version(1);
  m.set_subject("alice");
  m.set_skeleton_id(42);
  m.set_frame_number(7);
  m.set_capture_time_us(1'700'000'000'000'000);
  m.set_timecode("10:02:13:07");
  m.add_channels(1.0f);
  m.add_channels(-2.5f);
  m.set_timecode_rate(30);
  return m.SerializeAsString();
}

bool scans(const std::string& s) {
  FrameView v;
  return scan_frame(s, v);
}

bool protobuf_parses(const std::string& s) {
  v1::Frame m;
  return m.ParseFromArray(s.data(), static_cast<int>(s.size()));
}

std::string wire(std::initializer_list<int> b) {
  std::string s;
  for (int x : b) s += static_cast<char>(x);
  return s;
}

TEST(FrameWireScan, AcceptsTheValidFrame) {
  ASSERT_TRUE(scans(valid_frame()));
  ASSERT_TRUE(check_differential(valid_frame(), "valid frame"));
}

TEST(FrameWireScan, RejectsUnknownFieldNumbers) {
  for (const std::string& tail : {wire({0x48, 0x01}), wire({0x78, 0x01}), wire({0xb8, 0x01, 0}),
                                  wire({0x00}), wire({0x80, 0x02, 0x01})}) {
    EXPECT_FALSE(scans(valid_frame() + tail)) << hex(tail);
  }
  EXPECT_TRUE(protobuf_parses(valid_frame() + wire({0x48, 0x01})));
}

TEST(FrameWireScan, RejectsAWireTypeThatDoesNotMatchTheField) {
  const std::string tails[] = {
      wire({0x21, 1, 2, 3, 4, 5, 6, 7, 8}),  // frame_number as fixed64
      wire({0x18, 0x01}),                    // skeleton_id as varint
      wire({0x35, 1, 2, 3, 4}),              // timecode as fixed32
      wire({0x80, 0x01, 0x01}),              // style as varint
      wire({0x88, 0x01, 0x01}),              // weight as varint
      wire({0xa2, 0x01, 0x00}),              // processing_latency_us as bytes
  };
  for (const std::string& tail : tails) {
    EXPECT_FALSE(scans(valid_frame() + tail)) << hex(tail);
    EXPECT_TRUE(protobuf_parses(valid_frame() + tail)) << hex(tail);  // an unknown field to it
  }
}

TEST(FrameWireScan, RejectsAFieldSeenTwice) {
  for (const std::string& tail : {wire({0x20, 0x08}), wire({0x08, 0x01}), wire({0x12, 0x01, 'b'}),
                                  wire({0x19, 1, 2, 3, 4, 5, 6, 7, 8})}) {
    const std::string s = valid_frame() + tail;
    EXPECT_FALSE(scans(s)) << hex(tail);
    EXPECT_TRUE(protobuf_parses(s)) << hex(tail);  // the last one wins
  }
  // Twice in a frame without other fields too.
  EXPECT_FALSE(scans(wire({0xa0, 0x01, 0x05, 0xa0, 0x01, 0x05})));
}

TEST(FrameWireScan, RejectsUnpackedOrSplitChannels) {
  v1::Frame m;
  m.set_frame_number(1);
  const std::string base = m.SerializeAsString();
  const std::string unpacked = base + unpacked_channels(2);
  EXPECT_FALSE(scans(unpacked));
  EXPECT_TRUE(protobuf_parses(unpacked));
  const std::string split = valid_frame() + wire({0x3a, 4, 0, 0, 0x80, 0x3f});
  EXPECT_FALSE(scans(split));
  EXPECT_TRUE(protobuf_parses(split));
  // A packed run whose length is not a multiple of 4.
  const std::string ragged = base + wire({0x3a, 3, 0, 0, 0});
  EXPECT_FALSE(scans(ragged));
  EXPECT_FALSE(protobuf_parses(ragged));
}

TEST(FrameWireScan, RejectsTruncation) {
  const std::string s = valid_frame();
  EXPECT_FALSE(scans(s.substr(0, s.size() - 1)));
  EXPECT_FALSE(scans(wire({0x19, 1, 2, 3})));     // fixed64 cut short
  EXPECT_FALSE(scans(wire({0x8d, 0x01, 1, 2})));  // weight cut short
  EXPECT_FALSE(scans(wire({0x20, 0x80})));        // varint cut short
  EXPECT_FALSE(scans(wire({0x82})));              // two-byte tag cut short
}

TEST(FrameWireScan, RejectsAVarintOverTenBytes) {
  const std::string s = wire({0x20}) + std::string(10, '\x80') + wire({0x01});
  EXPECT_FALSE(scans(s));
  EXPECT_FALSE(protobuf_parses(s));
  const std::string ten = wire({0x20}) + std::string(9, '\x80') + wire({0x01});
  EXPECT_TRUE(scans(ten));
}

TEST(FrameWireScan, RejectsOverlongTagsAndLengths) {
  // Field 1 with a two-byte tag: protobuf reads it, scan_frame refuses it.
  EXPECT_FALSE(scans(wire({0x88, 0x00, 0x01})));
  EXPECT_TRUE(protobuf_parses(wire({0x88, 0x00, 0x01})));
  // A six-byte length: protobuf reads at most five.
  const std::string len6 = wire({0x32, 0x81, 0x80, 0x80, 0x80, 0x80, 0x00, 'a'});
  EXPECT_FALSE(scans(len6));
  EXPECT_FALSE(protobuf_parses(len6));
}

TEST(FrameWireScan, RejectsLengthsPastTheEndOrOverInt32Max) {
  EXPECT_FALSE(scans(valid_frame() + wire({0x32, 0x05, 'a'})));
  EXPECT_FALSE(scans(wire({0x3a, 0x08, 0, 0, 0, 0})));
  const std::string huge = wire({0x32, 0x80, 0x80, 0x80, 0x80, 0x08});  // 2^31
  EXPECT_FALSE(scans(huge + "x"));
  EXPECT_FALSE(scans(wire({0x12, 0xff, 0xff, 0xff, 0xff, 0x0f, 'x'})));  // 2^32 - 1
}

TEST(FrameWireScan, RejectsNonAsciiStrings) {
  for (int field : {2, 6, 16, 18}) {
    v1::Frame m;
    m.set_frame_number(3);
    const std::string text = "caf\xc3\xa9";  // valid UTF-8, so protobuf accepts it
    if (field == 2) m.set_subject(text);
    if (field == 6) m.set_timecode(text);
    if (field == 16) m.set_style(text);
    if (field == 18) m.set_action(text);
    const std::string s = m.SerializeAsString();
    EXPECT_FALSE(scans(s)) << "field " << field;
    EXPECT_TRUE(protobuf_parses(s)) << "field " << field;
  }
  // A high byte after eight ASCII ones (the word-at-a-time check's tail).
  EXPECT_FALSE(scans(wire({0x32, 10, 'a', 'a', 'a', 'a', 'a', 'a', 'a', 'a', 'a', 0xe9})));
  EXPECT_FALSE(scans(wire({0x32, 9, 'a', 'a', 'a', 'a', 'a', 'a', 'a', 0x80, 'a'})));
}

TEST(FrameWireScan, RejectsGroups) {
  // An empty group in field 4, and in an unknown field: protobuf keeps them
  // as unknown fields.
  EXPECT_FALSE(scans(valid_frame() + wire({0x4b, 0x4c})));
  EXPECT_TRUE(protobuf_parses(valid_frame() + wire({0x4b, 0x4c})));
  EXPECT_FALSE(scans(wire({0x23, 0x24})));
  EXPECT_FALSE(scans(wire({0x24})));  // an end-group tag alone
}

// ---------------------------------------------------------------------------
// No allocation.

TEST(FrameWire, ScanAndEncodeDoNotAllocate) {
  std::mt19937 g(9);
  std::vector<std::string> inputs;
  std::vector<OutCase> outs;
  for (int i = 0; i < 64; ++i) {
    inputs.push_back(random_input(g, i, i % 2 == 0).SerializeAsString());
    outs.push_back(random_out(g, i));
  }
  std::vector<unsigned char> buffer(1 << 16);
  const std::string mutated = valid_frame() + wire({0x48, 0x01});
  test::AllocationCounter allocs;
  std::size_t total = 0;
  int accepted = 0;
  for (int k = 0; k < 100; ++k) {
    for (const std::string& s : inputs) {
      FrameView v;
      accepted += scan_frame(s, v) ? 1 : 0;
      total += static_cast<std::size_t>(v.channel_count);
    }
    FrameView v;
    accepted += scan_frame(mutated, v) ? 1 : 0;
    for (const OutCase& c : outs) {
      const FrameOut f = c.frame();
      const std::size_t n = encoded_frame_size(f);
      if (n <= buffer.size())
        total += static_cast<std::size_t>(encode_frame(f, buffer.data()) - buffer.data());
    }
  }
  EXPECT_EQ(allocs.count(), 0) << "allocations in 6,400 scans and encodes";
  EXPECT_EQ(accepted, 6400);
  EXPECT_GT(total, 0u);
}

}  // namespace
}  // namespace restyle::io
