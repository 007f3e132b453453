// SPDX-License-Identifier: MIT
// The style library loader. The first byte chooses how the rest is read: odd,
// as a whole file; even, as the protobuf payload, which the harness frames
// with a correct header and CRC so that mutations reach the parser and the
// validation. A library that loads must validate, encode and decode to the
// same bytes, describe itself, compile for the live filter and run it on
// finite frames without writing a NaN or Inf (load_library's promise).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "restyle/core/live_filter.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/model_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace restyle;
  if (size == 0) return 0;
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::string bytes = (data[0] & 1) ? std::string(rest) : fuzz::frame_library_payload(rest);
  StyleLibrary lib;
  try {
    lib = io::decode_library(bytes, "fuzz.rslib");
  } catch (const io::FileError&) {
    return 0;
  }
  try {
    io::validate_library(lib, "fuzz.rslib");
  } catch (const io::FileError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    fuzz::fail("a decoded library does not validate");
  }
  const std::string encoded = io::encode_library(lib, "fuzz.rslib");
  const StyleLibrary again = io::decode_library(encoded, "fuzz-again.rslib");
  if (io::encode_library(again, "fuzz-again.rslib") != encoded) fuzz::fail("round trip differs");
  (void)io::describe_library(lib);

  const LiveModel live = LiveModel::compile(lib);
  if (live.channels != lib.skeleton.channel_count()) fuzz::fail("live model width");
  SubjectState state = make_subject_state(live);
  const std::vector<std::string> styles = live.style_names();
  if (!styles.empty()) set_style(live, state, styles.front(), 1.0f, 0.0f);
  // Frames: the first action's reference cycle, twice round, at 30 fps.
  const auto channels = static_cast<std::size_t>(live.channels);
  std::vector<float> in(channels), out(channels);
  if (live.actions.empty()) return 0;
  const LiveAction& a = live.actions.front();
  const std::size_t rows = a.reference.size() / channels;
  for (std::size_t f = 0; f < 2 * rows && f < 256; ++f) {
    bool finite = true;
    for (std::size_t c = 0; c < channels; ++c) {
      in[c] = a.reference[(f % rows) * channels + c];
      finite = finite && std::isfinite(in[c]);
    }
    (void)process(live, state, static_cast<std::int64_t>(f) * 33333, in.data(), out.data());
    if (!finite) continue;
    for (std::size_t c = 0; c < channels; ++c)
      if (!std::isfinite(out[c])) fuzz::fail("process() wrote a non-finite value for finite input");
  }
  return 0;
}
