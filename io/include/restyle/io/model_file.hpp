// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "restyle/core/skeleton.hpp"
#include "restyle/core/style_model.hpp"

namespace restyle::io {

// The newest library format this build writes and reads. Readers accept every
// version from 1 up to this one and reject newer files by name.
inline constexpr std::uint32_t kLibraryFormatVersion = 1;

// Bytes before the protobuf payload: magic, version, payload length, CRC-32.
inline constexpr std::size_t kLibraryHeaderBytes = 24;

// Writes `lib` to `path` atomically (write_file_atomic: a reader never sees a
// half-written file, and a failure leaves nothing behind). The library is
// validated first with the same rules load_library applies, so a file that
// cannot be loaded is never written. Throws FileError naming the path and the
// first problem. Allocates the whole encoded file in memory.
void save_library(const std::string& path, const StyleLibrary& lib);

// The bytes save_library writes: the framing header followed by the protobuf
// payload. Validates as save_library does; `path_for_errors` only names the
// destination in messages.
std::string encode_library(const StyleLibrary& lib, const std::string& path_for_errors);

// Reads and validates a library file. Throws FileError with one specific
// reason: missing file, empty file, not a library (bad magic), a newer format
// version, truncation, a CRC mismatch, an unparsable payload, or the first
// semantic problem (matrix shapes, masks, parents, K >= 1, N >= 2, finite
// values, stds > 0, ...). A library that loads can be handed to the live
// filter: every size it holds agrees with the skeleton and with K*N.
StyleLibrary load_library(const std::string& path);

// load_library on bytes already in memory (the fuzzing entry point): never
// reads past `bytes`, never trusts a length or index from it before checking.
StyleLibrary decode_library(std::string_view bytes, const std::string& path_for_errors);

// Throws FileError(path_for_errors, ...) naming the first rule `lib` breaks
// (the semantic rules load_library applies); returns when it is valid. For a
// trainer that wants to check a library before it is written.
void validate_library(const StyleLibrary& lib, const std::string& path_for_errors);

// Checks that `s` (a clip's or a stream subject's skeleton) has the layout the
// library was trained on: joint count, joint names, parents, each joint's
// channel order, and the up axis. Offsets may differ (a re-calibrated
// performer). Throws std::runtime_error naming the first mismatch, e.g. "model
// is for a 22-joint skeleton (joint_Root, Hips, ...), clip has 31 joints",
// where `what` ("clip", "subject alice") names the other side.
void check_skeleton_matches(const StyleLibrary& lib, const Skeleton& s, const std::string& what);

// The text `restyle inspect LIB` prints: the skeleton (joints, channels,
// layout id), then per action its base style, K, N, step period and step
// duration, the reference cycle, and every offset with its largest |Γ| in
// degrees and where it occurs. Several lines, each ending in '\n'.
std::string describe_library(const StyleLibrary& lib);

}  // namespace restyle::io
