// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "restyle/core/motion.hpp"
#include "restyle/io/errors.hpp"

namespace restyle::io {

// Parses the text of a BVH file: one ROOT, its joints in file order (parents
// before children), every joint's own channel list and order, every End Site
// (the first in Joint::end_site, further ones in Joint::extra_end_sites), and
// the MOTION block as frames x channels in file order (angles in degrees,
// lengths in the file's unit, taken to be "cm"; up axis Y).
//
// Accepts tabs or spaces, CRLF, blank lines, trailing spaces and scientific
// notation. Anything else that is wrong (empty or truncated text, a Frames:
// count that disagrees with the rows, a row with the wrong number of values,
// a non-numeric, NaN or infinite value, an unknown channel, a CHANNELS count
// that disagrees with its names, a second ROOT, a missing brace, a frame time
// that is not positive, a duplicate joint name) throws one FileError naming
// `path_for_errors`, the 1-based line and what was expected there.
// Allocates the skeleton and one frames x channels matrix.
Motion parse_bvh(std::string_view text, const std::string& path_for_errors);

// read_file(path) then parse_bvh; throws FileError.
Motion read_bvh(const std::string& path);

// The BVH text of `motion`: the hierarchy in depth-first order from the root
// with tab indentation, names, offsets, channel lists and End Sites as they
// are in the skeleton (End Sites after a joint's child joints); offsets and
// Frame Time in the shortest form that reads back to the same double; frame
// values with 6 decimals, trailing zeros trimmed (within 5e-7 of the value).
// Throws std::invalid_argument when the motion cannot be written as BVH: not
// exactly one root, a parent after its child, channel indices that disagree
// with the matrix, an empty or multi-line joint name, a duplicate name, a
// non-finite value or a frame time that is not positive.
std::string format_bvh(const Motion& motion);

// format_bvh then write_file_atomic: on any failure (including an invalid
// motion) throws FileError and leaves neither `path` nor a temporary file.
// Returns the path written (write_file_atomic's, for Existing::kKeep).
std::string write_bvh(const std::string& path, const Motion& motion,
                      Existing existing = Existing::kReplace);

// A BVH written a frame at a time, for takes too long to hold in memory (a
// recording at 120 Hz for hours): each row is formatted as format_bvh would,
// and goes into an unnamed spool file in the folder of `path`; finish()
// writes the header, which needs the frame count and time, then copies the
// rows behind it. The file's bytes are format_bvh's for the same frames.
// Holds one buffer of rows, and every row after the spool failed or could
// not be made (a full disk, no descriptor left): that costs memory, not
// frames. At the close the spool's copied parts are freed as the copy goes
// (holes punched), so the disk needs room for the BVH and 16 MB, once.
class BvhWriter {
 public:
  // Throws FileError naming `path` when the skeleton cannot be written as
  // BVH (format_bvh's reasons).
  BvhWriter(std::string path, const Skeleton& skeleton);
  ~BvhWriter();
  BvhWriter(const BvhWriter&) = delete;
  BvhWriter& operator=(const BvhWriter&) = delete;

  // One frame: the skeleton's channel_count() values in its channel order.
  // False, and nothing written, when a value is NaN or infinite.
  bool add(const float* values);
  // The last row again `times` times (a gap held); not before the first add.
  void repeat(std::uint64_t times);
  std::uint64_t rows() const { return rows_; }
  // 0, or the errno that stopped the spool or kept it from being made (the
  // rows since are in memory).
  int spool_error() const { return spool_error_; }
  // The header, the rows, then the file takes `path` (with Existing::kKeep,
  // when it exists, the first free numbered_path()); returns the name
  // taken. Throws FileError: for an invalid frame time, with the writer as it
  // was; for a failed write, with nothing left under any name and the writer
  // closed, as it is after a success.
  std::string finish(double frame_time_s, Existing existing = Existing::kReplace);

  const std::string& path() const { return path_; }

 private:
  void spool();

  std::string path_;
  std::string hierarchy_;     // the HIERARCHY block, written at the close
  std::vector<int> columns_;  // the motion columns in a row's order
  int spool_fd_ = -1;
  int spool_error_ = 0;
  bool finished_ = false;
  std::uint64_t spooled_ = 0;  // bytes in the spool file
  std::string buffer_;         // rows not yet spooled
  std::string last_row_;
  std::uint64_t rows_ = 0;
};

}  // namespace restyle::io
