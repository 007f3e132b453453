// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <cstdint>
#include <iterator>
#include <map>

namespace restyle::replay {

// The seconds a frame number between recorded frames, counted by value, and
// their median: the frame time a recorded file gets when the capture times
// say something else than the announced rate (replay/src/take.cpp).
//
// A take of hours holds millions of steps but few values: capture times are
// whole microseconds, so a source on a steady clock gives one or two (8333
// and 8334 us at 120 Hz) and a jittery one a few hundred. Counting them by
// value keeps the median exact in memory that does not grow with the take;
// a vector of every step was 8 bytes a frame (35 MB for 10 hours at 120 Hz).
//
// A source whose capture times are garbage gives a new value nearly every
// frame, and the map would grow with the take again (64 bytes a frame,
// docs/RELIABILITY.md entry 15). So at most kMaxDistinct values are held: past that, a value not
// seen before is counted with the nearest one held. The median stays exact
// for every stream of fewer values, and is the nearest value held for one
// of more (whose times say nothing steady anyway).
class FrameSteps {
 public:
  // The microseconds a frame number from (number0, us0) to (number1, us1),
  // both later. In 64 unsigned bits: garbage times far apart would overflow
  // a signed difference (us1 > us0, so the result is exact).
  static double per_number_us(std::uint64_t number0, std::int64_t us0, std::uint64_t number1,
                              std::int64_t us1) {
    return static_cast<double>(static_cast<std::uint64_t>(us1) - static_cast<std::uint64_t>(us0)) /
           static_cast<double>(number1 - number0);
  }
  static constexpr std::size_t kMaxDistinct = 4096;  // 256 KiB of map, full

  // One step; allocates only for a value not seen before, and never past
  // kMaxDistinct values.
  void add(double step_s) {
    ++count_;
    const auto at = counts_.lower_bound(step_s);
    if (at != counts_.end() && at->first == step_s) {
      ++at->second;
    } else if (counts_.size() < kMaxDistinct) {
      counts_.emplace_hint(at, step_s, 1);
    } else if (at == counts_.end()) {
      ++std::prev(at)->second;
    } else if (at == counts_.begin()) {
      ++at->second;
    } else {
      const auto below = std::prev(at);
      ++(step_s - below->first <= at->first - step_s ? below : at)->second;
    }
  }

  std::uint64_t count() const { return count_; }
  // The distinct values held: what the memory grows with.
  std::size_t distinct() const { return counts_.size(); }

  // The value at position count() / 2 of the steps in order (the upper of
  // the two middle ones for an even count); 0 with none.
  double median() const {
    std::uint64_t before = 0;
    const std::uint64_t middle = count_ / 2;
    for (const auto& [value, n] : counts_) {
      if (middle < before + n) return value;
      before += n;
    }
    return 0;
  }

 private:
  std::map<double, std::uint64_t> counts_;
  std::uint64_t count_ = 0;
};

}  // namespace restyle::replay
