// SPDX-License-Identifier: MIT
#pragma once

// What the three command lines (restyled, restyle, restyle-replay) share
// about CLI11. Header-only: it needs CLI11's headers, not a library, and
// nothing in restyle_io includes it.

#include <CLI/CLI.hpp>
#include <cmath>
#include <limits>
#include <string>

namespace restyle::io {

// CLI11 prints the error and returns codes of its own (104 a value that is
// not a number, 105 one out of its set, 106 a missing option, 109 an unknown
// one, ...); the README promises 2 for bad usage, and 0 stays 0 (--help).
inline int usage_exit(const CLI::App& app, const CLI::Error& e) {
  const int code = app.exit(e);
  return code == 0 ? 0 : 2;
}

// The largest value any of the options takes: most are floats, and CLI11
// reads a float option as a long double and casts it, so 1e39 would be inf.
inline constexpr double kLargestOption = std::numeric_limits<float>::max();

// A finite number above `min` (at least `min` when `inclusive`). CLI11's own
// checks (PositiveNumber, NonNegativeNumber, Range) let NaN through, since
// no comparison with it is true, and a double's range into a float option.
inline CLI::Validator finite_number(double min, bool inclusive, const std::string& name) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(text, v) || !(v <= kLargestOption) ||
            (inclusive ? v < min : v <= min))
          return "must be a finite number " + std::string(inclusive ? ">= " : "> ") +
                 (min == 0 ? std::string("0") : std::to_string(min)) + ", not " + text;
        return std::string();
      },
      name);
}
// A number from `min` to `max`, both included; NaN is not one of them.
inline CLI::Validator finite_range(double min, double max) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(text, v) || !(v >= min && v <= max))
          return "must be a number from " + CLI::detail::to_string(min) + " to " +
                 CLI::detail::to_string(max) + ", not " + text;
        return std::string();
      },
      "[" + CLI::detail::to_string(min) + " - " + CLI::detail::to_string(max) + "]");
}
// Any finite number (of a float's range), of either sign.
inline const CLI::Validator kFinite = CLI::Validator(
    [](std::string& text) -> std::string {
      double v = 0;
      if (!CLI::detail::lexical_cast(text, v) || !(std::fabs(v) <= kLargestOption))
        return "must be a finite number, not " + text;
      return std::string();
    },
    "FINITE");
inline const CLI::Validator kPositive = finite_number(0, false, "POSITIVE");
inline const CLI::Validator kNonNegative = finite_number(0, true, "NONNEGATIVE");

}  // namespace restyle::io
