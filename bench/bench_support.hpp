// SPDX-License-Identifier: MIT
// Inputs shared by the benchmarks and the load generator: style libraries and
// motion on the two skeletons the issue names, built in code so that no
// benchmark needs ../shared/data (the real takes are used when given).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "restyle/core/live_filter.hpp"
#include "restyle/core/motion.hpp"
#include "restyle/core/style_model.hpp"

namespace restyle::bench {

// The Bandai-like library: walk (normal -> elderly, normal -> active) and run
// (normal -> elderly), trained with the project's own training on synthetic
// takes (restyle synth) of `seconds` each, two takes per style. 22 joints,
// 132 channels (66 rotation). Allocates; takes a second or so.
StyleLibrary bandai_library(double seconds = 10);

// A synthetic normal walk on the Bandai-like skeleton, 30 fps.
Motion bandai_walk(double seconds, double start_phase = 0, std::uint64_t seed = 1);

// A CMU-style skeleton: 31 joints (Hips with 6 channels, every other joint 3
// rotation channels, Z Y X), 96 channels (93 rotation).
Skeleton cmu_skeleton();

// A gait on cmu_skeleton() at `fps`: every rotation channel is rest +
// A cos(2 pi phi) + B cos(4 pi phi), the right side half a cycle after the
// left, so the summed joint speed has its minima at the foot strikes (as
// synthesize_gait does for Bandai). `amplitude` scales A and B.
Motion cmu_gait(double seconds, double fps, double cycle_s = 32.0 / 30.0, double amplitude = 1.0,
                double start_phase = 0);

// A library for cmu_skeleton() built directly from the gait formula (no
// training): walk and run, each with one style "elderly". Allocates.
StyleLibrary cmu_library();

// Bytes of heap and inline storage a SubjectState holds (vector capacities,
// the style string's capacity, sizeof).
std::size_t subject_state_bytes(const SubjectState& s);

// Frames of a Motion as float rows (what a stream carries).
std::vector<float> float_frames(const Motion& m);

}  // namespace restyle::bench
