// SPDX-License-Identifier: MIT
// replay/frame_steps: the recorded frame time's median, by value.
#include "restyle/replay/frame_steps.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

namespace restyle::replay {
namespace {

// What Take::frame_time() took before: the element at size / 2 once the
// steps are in order.
double middle_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

TEST(FrameSteps, SmallCountsTakeTheUpperMiddle) {
  FrameSteps none;
  EXPECT_EQ(none.count(), 0u);
  EXPECT_EQ(none.median(), 0);
  FrameSteps odd;
  for (double s : {0.5, 0.1, 0.3}) odd.add(s);
  EXPECT_EQ(odd.median(), 0.3);
  FrameSteps even;
  for (double s : {0.4, 0.1, 0.3, 0.2}) even.add(s);
  EXPECT_EQ(even.median(), 0.3);
  FrameSteps repeats;  // the middle falls inside a run of one value
  for (double s : {0.2, 0.1, 0.2, 0.2, 0.9, 0.9}) repeats.add(s);
  EXPECT_EQ(repeats.median(), 0.2);
  EXPECT_EQ(repeats.distinct(), 3u);
}

// Two hours at 120 Hz from a jittery clock, with gaps that give steps of a
// fraction of a microsecond: the same median as every step sorted, held in
// as many entries as there are values.
TEST(FrameSteps, HoursOfStepsKeepTheMedianInTheMemoryOfTheirValues) {
  std::mt19937 random(7);
  std::uniform_int_distribution<int> jitter(-150, 150);
  std::uniform_int_distribution<int> gap(0, 999);
  FrameSteps steps;
  std::vector<double> every;
  const int frames = 864000;
  every.reserve(frames);
  for (int i = 0; i < frames; ++i) {
    const int numbers = gap(random) == 0 ? 3 : 1;  // one frame in 1000 comes after two lost
    const std::int64_t us = numbers * 8333 + jitter(random);
    const double s = static_cast<double>(us) / numbers * 1e-6;
    steps.add(s);
    every.push_back(s);
  }
  EXPECT_EQ(steps.count(), static_cast<std::uint64_t>(frames));
  EXPECT_EQ(steps.median(), middle_of(every));
  // 301 whole-microsecond values, and 301 more for the steps over three
  // frame numbers (24,999 ± 150 us in thirds).
  EXPECT_LE(steps.distinct(), 301u + 301u);
  EXPECT_GE(steps.distinct(), 301u);
}

}  // namespace
}  // namespace restyle::replay
