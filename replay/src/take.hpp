// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "restyle/core/motion.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/frame_steps.hpp"
#include "restyle/replay/recorder.hpp"

namespace restyle::replay {

// One subject's take as a recording sees it, whatever the file: its skeleton,
// the frames a file of `format` holds, the gaps in their numbers, the styles
// the daemon applied, and a BVH's rows. The recorder feeds it from the
// stream; `repair -o FILE.bvh` feeds it from a native recording, so that a
// BVH made after a crash holds what the recorder would have written.
struct Take {
  Take(std::string name, RecordFormat format, std::uint64_t max_frames);

  // A SkeletonUpdate, parsed, and its bytes. The first valid one makes the
  // take ready; a later change is noted. True when `raw` is a payload a
  // native file records (the first skeleton, or one that differs from the
  // last recorded).
  bool skeleton(const v1::SkeletonUpdate& update, std::string_view raw);
  // Whether frames are taken now: a skeleton is known, no end of stream, no
  // --frames limit reached.
  bool open() const { return has_skeleton && !eos && !full; }
  // A frame, parsed; call only when open(). True when it is recorded; false
  // when a BVH cannot hold it (another layout, not after the last frame, a
  // value NaN or infinite), counted in sum.ignored. For a BVH, the first
  // frame makes the BvhWriter of `bvh_path`, and throws its FileError when
  // the skeleton is one a BVH cannot hold: nothing is counted then.
  bool frame(const v1::Frame& f);
  // Whether `f` starts the take again: a BVH take that holds frames, and a
  // frame number below its last one at a later capture time (a source that
  // restarted counts from its first frame again). A BVH holds increasing
  // frames only, so the recorder starts a new take there, where frame()
  // would leave every frame out until the numbers passed the old ones.
  bool restarts(const v1::Frame& f) const;
  // The end of the stream; true when a native file records it.
  bool end_of_stream();

  // The frame time a file gets: the announced rate when the capture times
  // agree with it, else what they say.
  double frame_time() const;
  // BVH rows so far: frames and the held frames filling gaps.
  std::uint64_t rows() const { return bvh ? bvh->rows() : 0; }
  // Writes the BVH (format kBvh, after a frame was taken); the name taken.
  // Throws io::FileError.
  std::string write_bvh(io::Existing existing);

  std::string name;
  RecordFormat format;
  std::uint64_t max_frames;
  bool has_skeleton = false;
  Skeleton skeleton_;
  std::uint64_t layout = 0;
  std::string skeleton_bytes;  // the first v1::Skeleton, to notice changes
  std::string last_update;     // the last SkeletonUpdate payload recorded
  double nominal_hz = 0;
  bool eos = false;
  bool full = false;
  // The BVH (format kBvh): where it goes (set before the first frame), and
  // its rows, spooled to disk as they come.
  std::string bvh_path;
  std::unique_ptr<io::BvhWriter> bvh;
  // The frame time's evidence: the seconds a frame number between each two
  // recorded frames in a row whose number and capture time both went
  // forward, counted by value, and the last recorded frame's.
  FrameSteps steps;
  std::uint64_t last_number = 0;
  std::int64_t last_capture_us = 0;
  // A BVH: the frame number of its last row, recorded or held over for a
  // frame it could not hold (a NaN); what a gap is measured from.
  std::uint64_t last_row = 0;
  RecordSubjectSummary sum;
  // sum.frames when a later skeleton was noted in sum.note (else none): a
  // restart right after it makes that skeleton the next take's.
  std::optional<std::uint64_t> skeleton_noted_at;
  std::string last_style;
  int style_changes = 0;
  bool any_style = false;
  std::string style_list;

  // Counts a jump from the last frame (a BVH: its last row) to `number` as a
  // gap, and in a BVH holds the last row over for the numbers missing.
  void fill_gap_to(std::uint64_t number);

  // One frame not recorded, for `why`.
  void leave_out(NotRecorded why) {
    ++sum.left_out[why];
    ++sum.ignored;
  }
};

}  // namespace restyle::replay
