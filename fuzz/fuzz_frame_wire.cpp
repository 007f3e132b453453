// SPDX-License-Identifier: MIT
// The Frame wire codec (io/frame_wire.hpp) against protobuf. Whenever
// scan_frame accepts the input, protobuf must parse the same bytes to the same
// field values, and the view re-encoded by encode_frame (version, subject and
// the output fields overwritten as the daemon does, on both sides) must equal
// protobuf's serialisation of the parsed message. Any input protobuf parses
// is also re-encoded field by field, so the encoder sees the fuzzer's values.
#include <google/protobuf/stubs/logging.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "restyle/io/frame_wire.hpp"
#include "restyle/io/stream.hpp"

namespace {

using restyle::io::FrameOut;
using restyle::io::FrameView;
namespace v1 = restyle::v1;

std::string encode(const FrameOut& f) {
  std::string s(restyle::io::encoded_frame_size(f), '\0');
  unsigned char* dst = reinterpret_cast<unsigned char*>(s.data());
  if (restyle::io::encode_frame(f, dst) != dst + s.size())
    restyle::fuzz::fail("encode_frame wrote other than encoded_frame_size bytes");
  const std::size_t bound = restyle::io::encoded_frame_bound(f);
  if (bound < s.size() || bound - s.size() > restyle::io::kFrameBoundSlack)
    restyle::fuzz::fail("encoded_frame_bound is not within its slack above the size");
  return s;
}

FrameOut out_of(const v1::Frame& m) {
  FrameOut f;
  f.version = m.version();
  f.subject = m.subject();
  f.skeleton_id = m.skeleton_id();
  f.frame_number = m.frame_number();
  f.capture_time_us = m.capture_time_us();
  f.timecode = m.timecode();
  f.channels = m.channels().data();
  f.channel_count = m.channels_size();
  f.timecode_rate = m.timecode_rate();
  f.style = m.style();
  f.weight = m.weight();
  f.action = m.action();
  f.phase = m.phase();
  f.processing_latency_us = m.processing_latency_us();
  f.status = m.status();
  f.pass_reason = m.pass_reason();
  return f;
}

// What the daemon writes over an input frame, here from the input's size so
// that zero and non-zero values both occur.
void overwrite(v1::Frame& m, std::size_t size) {
  m.set_version(restyle::io::kStreamProtocolVersion);
  m.set_subject("alice");
  m.set_style(size % 3 ? "elderly" : "");
  m.set_weight(size % 2 ? 0.75f : 0.0f);
  m.set_action(size % 5 ? "walk" : "");
  m.set_phase(size % 7 ? 0.25f : -0.0f);
  m.set_processing_latency_us(static_cast<std::uint32_t>(size));
  m.set_status(size % 2 ? v1::FRAME_STATUS_RESTYLED : v1::FRAME_STATUS_PASS_THROUGH);
  m.set_pass_reason(size % 2 ? v1::PASS_REASON_NONE : v1::PASS_REASON_NOT_CONFIDENT);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using restyle::fuzz::fail;
  // Invalid UTF-8 makes protobuf log a line per input; errors are not news here.
  static const bool quiet = (google::protobuf::SetLogHandler(nullptr), true);
  (void)quiet;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  v1::Frame m;
  const bool parsed = m.ParseFromArray(data, static_cast<int>(size));
  FrameView v;
  if (restyle::io::scan_frame(bytes, v)) {
    if (!parsed) fail("scan_frame accepted bytes protobuf refuses");
    if (m.GetReflection()->GetUnknownFields(m).field_count() != 0)
      fail("scan_frame accepted unknown fields");
    if (v.skeleton_id != m.skeleton_id() || v.frame_number != m.frame_number() ||
        v.capture_time_us != m.capture_time_us() || v.timecode != m.timecode() ||
        v.timecode_rate != m.timecode_rate() || v.channel_count != m.channels_size())
      fail("scan_frame's fields differ from protobuf's");
    const std::size_t channel_bytes = 4 * static_cast<std::size_t>(v.channel_count);
    if (channel_bytes > 0 && (v.channels < data || v.channels + channel_bytes > data + size ||
                              std::memcmp(v.channels, m.channels().data(), channel_bytes) != 0))
      fail("scan_frame's channels differ from protobuf's");
    std::vector<float> channels(static_cast<std::size_t>(v.channel_count));
    if (channel_bytes > 0) std::memcpy(channels.data(), v.channels, channel_bytes);
    v1::Frame out = m;
    overwrite(out, size);
    FrameOut f = out_of(out);
    f.skeleton_id = v.skeleton_id;
    f.frame_number = v.frame_number;
    f.capture_time_us = v.capture_time_us;
    f.timecode = v.timecode;
    f.channels = channels.data();
    f.channel_count = v.channel_count;
    f.timecode_rate = v.timecode_rate;
    if (encode(f) != out.SerializeAsString())
      fail("the scanned frame re-encodes to other bytes than protobuf's");
  }
  if (parsed) {
    m.DiscardUnknownFields();
    if (encode(out_of(m)) != m.SerializeAsString())
      fail("encode_frame differs from protobuf on a parsed frame");
  }
  return 0;
}
