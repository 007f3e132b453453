// SPDX-License-Identifier: MIT
#include "restyle/core/resample.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "restyle/core/angles.hpp"

namespace restyle {
namespace {

// A microsecond of slack on the clip's end, so that durations that are whole
// multiples of the output frame time in decimal (2 s at 20 Hz) keep their last
// frame despite binary rounding of the frame times.
constexpr double kEndSlackS = 1e-6;

void check_frame_time(double s, const char* what) {
  if (!(std::isfinite(s) && s > 0))
    throw std::invalid_argument(std::string(what) + " must be a finite number of seconds > 0, is " +
                                std::to_string(s));
}

}  // namespace

int resampled_frame_count(int frames, double from_frame_time_s, double to_frame_time_s) {
  check_frame_time(from_frame_time_s, "input frame time");
  check_frame_time(to_frame_time_s, "output frame time");
  if (frames <= 0) return 0;
  const double duration_s = (frames - 1) * from_frame_time_s;
  return static_cast<int>(std::floor((duration_s + kEndSlackS) / to_frame_time_s)) + 1;
}

Motion resample(const Motion& clip, double frame_time_s) {
  check_frame_time(frame_time_s, "resampling frame time");
  Motion out;
  out.skeleton = clip.skeleton;
  out.frame_time_s = frame_time_s;
  const int n = clip.frame_count();
  const int channels = clip.channel_count();
  const int frames = resampled_frame_count(n, clip.frame_time_s, frame_time_s);
  out.values.resize(frames, channels);
  if (frames == 0) return out;
  if (frame_time_s == clip.frame_time_s) {
    out.values = clip.values;
    return out;
  }

  // Where output frame k falls: between input frames i and i + 1, a fraction
  // f of the way. Computed once for every channel.
  std::vector<int> below(static_cast<std::size_t>(frames));
  std::vector<double> frac(static_cast<std::size_t>(frames));
  const double ratio = frame_time_s / clip.frame_time_s;
  for (int k = 0; k < frames; ++k) {
    double x = k * ratio;
    // An output time that is an input frame's time up to rounding of the
    // ratio (30 -> 20 Hz: ratio 1.5000000000000002) takes that frame's value.
    const double nearest = std::round(x);
    if (std::fabs(x - nearest) < 1e-9) x = nearest;
    int i = static_cast<int>(std::floor(x));
    double f = x - i;
    if (i >= n - 1) {  // the last frame (within the end slack): no neighbour after it
      i = n - 1;
      f = 0.0;
    }
    below[static_cast<std::size_t>(k)] = i;
    frac[static_cast<std::size_t>(k)] = f;
  }

  std::vector<double> unwrapped(static_cast<std::size_t>(n));
  for (int c = 0; c < channels; ++c) {
    const bool rotation = is_rotation(clip.skeleton.channel_at(c));
    for (int i = 0; i < n; ++i) unwrapped[static_cast<std::size_t>(i)] = clip.values(i, c);
    if (rotation) unwrap_deg(unwrapped.data(), n);
    for (int k = 0; k < frames; ++k) {
      const int i = below[static_cast<std::size_t>(k)];
      const double f = frac[static_cast<std::size_t>(k)];
      const double a = clip.values(i, c);
      if (f == 0.0) {
        out.values(k, c) = a;
        continue;
      }
      // The step on the unwrapped series is the short arc between the two
      // neighbours; adding it to the raw earlier value keeps that value's
      // branch (unwrapping only ever shifts a value by whole turns).
      const double step =
          unwrapped[static_cast<std::size_t>(i) + 1] - unwrapped[static_cast<std::size_t>(i)];
      out.values(k, c) = a + f * step;
    }
  }
  return out;
}

}  // namespace restyle
