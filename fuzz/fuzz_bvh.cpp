// SPDX-License-Identifier: MIT
// The BVH parser: any text either parses or throws FileError; what parses
// writes back (format_bvh) and reads again to the same layout, frame count,
// frame time and values.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string_view>

#include "fuzz_support.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace restyle;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  Motion m;
  try {
    m = io::parse_bvh(text, "fuzz.bvh");
  } catch (const io::FileError&) {
    return 0;
  }
  if (m.values.cols() != m.skeleton.channel_count()) fuzz::fail("frame width != channel count");
  if (!(m.frame_time_s > 0)) fuzz::fail("accepted a frame time that is not positive");
  for (Eigen::Index i = 0; i < m.values.size(); ++i)
    if (!std::isfinite(m.values.data()[i])) fuzz::fail("accepted a non-finite value");
  std::string again;
  try {
    again = io::format_bvh(m);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "%s\n", e.what());
    fuzz::fail("a parsed motion cannot be written back");
  }
  Motion back;
  try {
    back = io::parse_bvh(again, "fuzz-again.bvh");
  } catch (const io::FileError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    fuzz::fail("format_bvh wrote text parse_bvh rejects");
  }
  if (back.skeleton.layout_id() != m.skeleton.layout_id()) fuzz::fail("layout changed");
  if (back.values.rows() != m.values.rows() || back.values.cols() != m.values.cols())
    fuzz::fail("shape changed");
  if (back.frame_time_s != m.frame_time_s) fuzz::fail("frame time changed");
  for (Eigen::Index i = 0; i < m.values.size(); ++i) {
    const double a = m.values.data()[i], b = back.values.data()[i];
    if (!(std::abs(a - b) <= 5e-7 + 1e-12 * std::abs(a))) fuzz::fail("a value changed");
  }
  return 0;
}
