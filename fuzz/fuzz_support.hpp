// SPDX-License-Identifier: MIT
// What the fuzz targets share: the model the daemon targets serve, a daemon
// on inproc endpoints, and the record framing of the stream and control
// inputs (the seed generator writes the same framing).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "restyle/core/style_model.hpp"
#include "restyle/daemon/daemon.hpp"

namespace restyle::fuzz {

// Aborts with `what` on stderr: a property the code promises does not hold.
[[noreturn]] void fail(const char* what);

// A walk library trained from the synthetic walker (normal -> elderly, and
// -> exhausted) on the Bandai-like skeleton, 8 samples a step, built once per
// process.
const StyleLibrary& synth_library();

// The library file the daemon targets serve: $RESTYLE_FUZZ_MODEL when set,
// else synth_library() saved once to a temporary file.
const std::string& model_path();

// A daemon serving model_path() on inproc:// endpoints, logging off, with
// `max_subjects` tracked at once and style "elderly" selected.
std::unique_ptr<daemon::Daemon> make_daemon(int max_subjects = 8);

// Stream and control inputs are a sequence of records:
//   [u8 kind][u8 subject][u16 little-endian length][length bytes]
// (a record cut off by the end of the input takes what is there).
struct Record {
  std::uint8_t kind = 0;
  std::uint8_t subject = 0;
  std::string_view bytes;
};
class RecordReader {
 public:
  explicit RecordReader(std::string_view data) : data_(data) {}
  bool next(Record* r);

 private:
  std::string_view data_;
};
std::string record(std::uint8_t kind, std::uint8_t subject, std::string_view bytes);

// The stream target's record kinds (kind % 4) and subjects (subject % 8:
// 0..2 name "alice", "bob", "carol"; the rest "s<subject>", a flood).
enum StreamKind : std::uint8_t { kFrame = 0, kSkeleton = 1, kEos = 2, kRawTopic = 3 };
std::string subject_name(std::uint8_t subject);

// The style library file framing (magic, version, length, CRC-32) around a
// payload, so that mutations of the payload get past the CRC.
std::string frame_library_payload(std::string_view payload);

}  // namespace restyle::fuzz
