// SPDX-License-Identifier: MIT
#pragma once

#include <string>
#include <string_view>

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

}  // namespace restyle::io
