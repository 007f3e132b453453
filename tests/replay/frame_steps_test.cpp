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

// A source whose capture times are garbage (a new step value nearly every
// frame) does not grow the memory with the take; the steady steps among
// them still give the median.
TEST(FrameSteps, GarbageTimesAreHeldInBoundedMemory) {
  std::mt19937 random(11);
  std::uniform_real_distribution<double> garbage(1e-6, 1e3);
  std::uniform_int_distribution<int> which(0, 2);
  FrameSteps steps;
  std::vector<double> every;
  for (int i = 0; i < 300000; ++i) {
    // A third garbage; two thirds 8333 or 8334 us.
    const int w = which(random);
    const double s = w == 0 ? garbage(random) : (w == 1 ? 8333e-6 : 8334e-6);
    steps.add(s);
    every.push_back(s);
  }
  EXPECT_EQ(steps.count(), 300000u);
  EXPECT_EQ(steps.distinct(), FrameSteps::kMaxDistinct);
  // The true median is one of the steady values, and so is this one.
  EXPECT_EQ(steps.median(), middle_of(every));
  // Values past the bound are counted with the nearest one held: the first
  // and the last held take those below and above them.
  FrameSteps edges;
  for (std::size_t i = 0; i < FrameSteps::kMaxDistinct; ++i)
    edges.add(1.0 + static_cast<double>(i));
  for (int i = 0; i < 10000; ++i) edges.add(1e9);  // above every value held
  EXPECT_EQ(edges.distinct(), FrameSteps::kMaxDistinct);
  EXPECT_EQ(edges.median(), static_cast<double>(FrameSteps::kMaxDistinct));
  for (int i = 0; i < 30000; ++i) edges.add(-5.0);  // below every value held
  EXPECT_EQ(edges.median(), 1.0);
  FrameSteps between;
  for (std::size_t i = 0; i < FrameSteps::kMaxDistinct; ++i) between.add(static_cast<double>(i));
  for (int i = 0; i < 10000; ++i) between.add(2.75);  // nearer 3 than 2
  EXPECT_EQ(between.median(), 3.0);
}

}  // namespace
}  // namespace restyle::replay
