// SPDX-License-Identifier: MIT
#pragma once

#include <vector>

#include "restyle/core/motion.hpp"
#include "restyle/core/segmentation.hpp"

namespace restyle {

// Piecewise time warping (paper §4, generalised to K pieces): each step of
// `cycle` (boundary b_k to b_k+1, both included) is resampled linearly to
// `samples_per_step` + 1 points and its last point dropped, so the K steps
// land on K * samples_per_step canonical samples. Rows = canonical samples.
// Allocates the result.
MotionMatrix warp_cycle(const MotionMatrix& unwrapped, const Cycle& cycle, int samples_per_step);

// Per-sample mean of equally shaped warped cycles. Rotation channels
// (`is_angle` = 1) take the circular mean, in [-180, 180); others the
// arithmetic mean. Allocates the result.
MotionMatrix mean_of_cycles(const std::vector<MotionMatrix>& cycles,
                            const std::vector<char>& is_angle);

// Canonical phase (in samples, [0, K*N)) of every frame of a clip whose
// labelled boundaries are `b`: linear between neighbouring boundaries, parity
// p's step spanning [p*N, (p+1)*N) (parity 0 only for K = 1). Frames before the
// first and after the last boundary continue at `step_frames` per step.
// `inside` is set to 1 for frames between the first and last boundary.
void phase_of_frames(const LabelledBoundaries& b, int frames, int steps_per_cycle,
                     int samples_per_step, double step_frames, std::vector<double>& phase,
                     std::vector<char>& inside);

// Row `phase` of a periodic canonical cycle, linearly interpolated between
// neighbouring samples (the last sample's neighbour is sample 0). Writes
// `cycle.cols()` values to `out`; no allocation.
void sample_cycle(const MotionMatrix& cycle, double phase, double* out);

}  // namespace restyle
