// SPDX-License-Identifier: MIT
// The native recording reader (io/recording.hpp): any bytes either decode or
// throw FileError; a recording that decodes encodes back to bytes that decode
// to the same messages, and to the same bytes again. salvage_recording never
// crashes, keeps only records that can be written again, and reads a whole
// file as decode does.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/recording.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace restyle;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  (void)io::is_recording(bytes);
  // Salvage: whatever it keeps can be written (every payload decodes), and
  // on a file that decodes it keeps all of it and finds no damage.
  io::SalvagedRecording salvaged;
  bool header_ok = true;
  try {
    salvaged = io::salvage_recording(bytes, "fuzz.rsrec");
  } catch (const io::FileError&) {
    header_ok = false;
  }
  if (header_ok) {
    try {
      (void)io::encode_recording(salvaged.recording, "fuzz-salvaged.rsrec");
    } catch (const io::FileError& e) {
      std::fprintf(stderr, "%s\n", e.what());
      fuzz::fail("a salvaged recording cannot be encoded");
    }
    std::size_t before = 0;
    for (const io::RecordingDamage& d : salvaged.damage) {
      if (d.offset < before || d.offset > d.end || d.end > bytes.size() || d.why.empty())
        fuzz::fail("a damage outside the file, out of order, overlapping or unexplained");
      before = d.end;
    }
  }
  io::Recording rec;
  try {
    rec = io::decode_recording(bytes, "fuzz.rsrec");
  } catch (const io::FileError&) {
    return 0;
  }
  if (!header_ok || !salvaged.damage.empty() || !salvaged.ended ||
      salvaged.recording.messages.size() != rec.messages.size())
    fuzz::fail("salvage differs from decode on a whole file");
  if (salvaged.recording.closed_us != rec.closed_us || salvaged.recording.subject != rec.subject ||
      salvaged.recording.protocol_version != rec.protocol_version)
    fuzz::fail("salvage read another header or end of a whole file");
  for (std::size_t i = 0; i < rec.messages.size(); ++i)
    if (salvaged.recording.messages[i].payload != rec.messages[i].payload ||
        salvaged.recording.messages[i].kind != rec.messages[i].kind ||
        salvaged.recording.messages[i].received_us != rec.messages[i].received_us)
      fuzz::fail("salvage changed a message of a whole file");
  std::string encoded;
  try {
    encoded = io::encode_recording(rec, "fuzz.rsrec");
  } catch (const io::FileError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    fuzz::fail("a decoded recording cannot be encoded");
  }
  const io::Recording back = io::decode_recording(encoded, "fuzz-again.rsrec");
  if (back.subject != rec.subject || back.messages.size() != rec.messages.size() ||
      back.frame_count() != rec.frame_count())
    fuzz::fail("round trip changed the recording");
  for (std::size_t i = 0; i < rec.messages.size(); ++i)
    if (back.messages[i].kind != rec.messages[i].kind ||
        back.messages[i].payload != rec.messages[i].payload ||
        back.messages[i].received_us != rec.messages[i].received_us)
      fuzz::fail("round trip changed a message");
  if (io::encode_recording(back, "fuzz-again.rsrec") != encoded) fuzz::fail("encoding not stable");
  return 0;
}
