// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "restyle/io/recording.hpp"

namespace restyle::replay {

// What `restyle-replay repair IN -o OUT` kept of a native recording and what
// it lost, for the report.
struct RepairSummary {
  std::string input, output;
  std::uint32_t input_version = 0;       // the file's format version (1 is upgraded)
  std::uint64_t frames = 0;              // frames written
  std::uint64_t other_records = 0;       // skeleton and end-of-stream records written
  std::uint64_t first_frame_number = 0;  // of the frames written
  std::uint64_t last_frame_number = 0;
  std::uint64_t gaps = 0;                     // jumps in the frame numbers written
  std::uint64_t missing = 0;                  // frame numbers missing in those jumps
  std::uint64_t frames_without_skeleton = 0;  // dropped: no skeleton before them survived
  bool bvh = false;                           // written as a BVH (OUT ends in .bvh)
  std::uint64_t not_in_bvh = 0;  // frames a BVH cannot hold (another layout, out of order)
  std::string not_in_bvh_why;    // "2 out of order, 1 with a NaN or infinity"
  std::uint64_t held_bad = 0;    // BVH rows held over for frames with a NaN or infinity
  std::uint64_t rows = 0;        // BVH rows written (frames + held frames)
  std::uint64_t held = 0;        // BVH rows filled by holding the frame before
  double frame_time_s = 0;       // the BVH's frame time
  bool ended = false;            // the input's end record was found
  std::vector<io::RecordingDamage> damage;
};

// Reads `input` with io::salvage_recording and writes what it kept to
// `output`, atomically: a whole format-2 recording that `play` reads, or,
// when `output` ends in .bvh, the BVH `record` would have written of those
// frames (gaps held, the stream's frame time). Frames left before any
// skeleton are dropped and counted: nothing can read them. Throws UsageError
// when `output` is `input` (the damaged original is kept), io::FileError
// when `output` exists and `overwrite` is false, the input cannot be read,
// its header is bad, no frame is left to write, or the output cannot be
// written (then nothing is written). Without `overwrite`, an `output` made
// by another program while the repair ran is kept: the summary's output is
// then the next free numbered name. The input is mapped and each record
// kept is written as it is found: memory does not grow with the file.
RepairSummary repair_recording(const std::string& input, const std::string& output,
                               bool overwrite = false);

// The frames repair_recording() writes into a native file of the recording
// `bytes` (read from `path`), holding none of them: for play's error, which
// says how many a repair keeps. FileError for a header that is bad. `stop`
// as io::salvage_records's.
std::uint64_t repairable_frames(std::string_view bytes, const std::string& path,
                                const std::function<bool()>& stop = {});

// The report: one line of what was written, then one line a damage (the first
// eight; more are counted).
std::string format_repair(const RepairSummary& summary);

}  // namespace restyle::replay
