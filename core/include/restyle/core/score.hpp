// SPDX-License-Identifier: MIT
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "restyle/core/motion.hpp"
#include "restyle/core/segmentation.hpp"

namespace restyle {

// The scorer of `eval/stylescore.py`, in C++ and pure (no file I/O): same
// definitions, same numbers (the real-data test holds the two to 1e-6).
// Everything here allocates; none of it is for the live path.

// Samples per step of a mean cycle (stylescore's L / 2).
constexpr int kScoreSamplesPerStep = 32;

// What the scorer derives from the base-style reference clip: the channels
// it scores (default_phi_channels), the reference's own step period, and
// the parity reference built from its boundaries.
struct ScoreReference {
  std::vector<char> channels;  // per frame channel: 1 = scored
  double step_period_s = 0;    // the reference's autocorrelation step, seconds
  ParityReference parity;
};
// Throws std::runtime_error("too few steps for a reference") when the
// reference has fewer than 4 boundaries.
ScoreReference make_score_reference(const Motion& base_ref);

// The gait cycles (K = 2) of a clip as the scorer cuts them: minima of Φ at
// least 0.6 of the reference's step apart, parity from the reference.
// `unwrapped` is unwrap_rotations(clip).
std::vector<Cycle> score_cycles(const ScoreReference& ref, const Motion& clip,
                                const MotionMatrix& unwrapped);

// Mean cycle of a clip: each step of each cycle is resampled
// piecewise-linearly (numpy.interp) to samples_per_step + 1 samples including
// its end frame, the last sample dropped, so a K-step cycle has
// K * samples_per_step rows; rotation channels are averaged as W0 + mean(wrap(W
// - W0)) with W0 the first cycle (degrees, not wrapped into a range), other
// channels arithmetically. Frames x channels in, (K * N) x channels out.
// Throws std::runtime_error("no complete gait cycle found") for no cycles.
MotionMatrix mean_cycle(const Skeleton& s, const MotionMatrix& unwrapped,
                        const std::vector<Cycle>& cycles,
                        int samples_per_step = kScoreSamplesPerStep);

// RMS over rows and the chosen channels of the wrapped difference, degrees.
double cycle_distance(const MotionMatrix& a, const MotionMatrix& b,
                      const std::vector<char>& channels);

// `values` (sampled every src_frame_time_s) resampled by numpy.interp onto
// 0, dst, 2 dst, ... up to its last frame time; returned unchanged when the
// two frame times differ by less than 1e-6 s.
MotionMatrix at_rate(const MotionMatrix& values, double src_frame_time_s, double dst_frame_time_s);

// RMS third difference over time on the chosen channels divided by
// frame_time_s^3: degrees / s^3. NaN for fewer than 4 frames.
double jerk_rms(const MotionMatrix& values, double frame_time_s, const std::vector<char>& channels);

// Mean horizontal speed (length units / s) of the feet (joints with "toe" in
// the lowercased name, else "foot") over the frame pairs in which both
// frames are in the lowest fifth of that foot's height range (up axis Y, as
// the scorer). Empty when there are no feet or no such frames.
std::optional<double> foot_skate(const Motion& clip);

struct StyleScore {
  double input_dist = 0;   // d(input, truth), degrees
  double output_dist = 0;  // d(output, truth)
  double floor_dist = 0;   // d(truth_other, truth); valid when has_floor
  bool has_floor = false;
  // (input_dist - output_dist) / (input_dist - floor_dist); undefined when
  // there is no floor or the denominator is <= 1e-9.
  bool gap_defined = false;
  double gap_closed = 0;
  double jerk_input = 0;  // degrees / s^3, all at the output's frame time
  double jerk_truth = 0;
  double jerk_output = 0;
  double jerk_ratio = 0;  // output / max(input, truth)
  // Defined when the input's foot skate is defined and non-zero and the
  // output's is defined (the scorer's `if si and so is not None`).
  bool has_foot_skate = false;
  double foot_skate_input = 0;  // length units / s
  double foot_skate_output = 0;
  double foot_skate_ratio = 0;
  int cycles_input = 0;
  int cycles_output = 0;
  int cycles_truth = 0;
  int frames_input = 0;
  int frames_output = 0;
  double frame_time_input_s = 0;
  double frame_time_output_s = 0;
  // max |output - input| over the root joint's position channels; defined
  // when frame times (1e-6 s) and frame counts match and the root has any.
  bool has_root_translation_change = false;
  double root_translation_change = 0;
};

// stylescore.py's report for (base_ref, input, output, truth, truth_other).
// truth_other may be null (no floor, no gap_closed). Throws
// std::runtime_error: "<role>: skeleton channels differ" when the rotation
// channel names of a clip differ from base_ref's, "too few steps for a
// reference", "<role>: no complete gait cycle found".
StyleScore score_restyle(const Motion& base_ref, const Motion& input, const Motion& output,
                         const Motion& truth, const Motion* truth_other);

}  // namespace restyle
