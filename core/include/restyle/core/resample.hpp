// SPDX-License-Identifier: MIT
#pragma once

#include "restyle/core/motion.hpp"

namespace restyle {

// Frames a clip of `frames` frames `from_frame_time_s` apart holds when it is
// resampled to `to_frame_time_s`: every k >= 0 with k·to <= (frames - 1)·from
// (to within a microsecond, so that 2 s at 30 Hz gives 41 frames at 20 Hz and
// not 40 by rounding). 0 for an empty clip. Both times must be > 0.
int resampled_frame_count(int frames, double from_frame_time_s, double to_frame_time_s);

// The clip resampled in time: output frame k is the clip at time
// k · frame_time_s (from its frame 0), linearly interpolated between the two
// nearest input frames. Rotation channels are interpolated on the short arc:
// the step between the two neighbours is taken after unwrapping
// (unwrap_deg), so a channel going 178 -> -178 passes through 180, never
// back through 0. Each output value stays on the branch of the earlier
// neighbour (a value at an input frame's time is that frame's value exactly,
// bit for bit; between 178 and -178 it is 179, 180, 181 ... as the unwrapped
// series has it). Position channels are interpolated linearly. The skeleton
// is copied; frame_time_s of the result is `frame_time_s` exactly. When the
// rates are equal the values are a bit-identical copy.
//
// Throws std::invalid_argument when frame_time_s is not a finite number > 0.
// Allocates the output matrix (and one column of scratch).
Motion resample(const Motion& clip, double frame_time_s);

}  // namespace restyle
