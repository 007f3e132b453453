// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>

#include "restyle/core/skeleton.hpp"

namespace restyle {

// Frames x channels, the paper's matrix A (eq. 1-2): row i is the BVH channel
// vector of frame i in skeleton order. Angles in degrees, lengths in the
// skeleton's unit. Row major so that one frame is contiguous.
using MotionMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Motion {
  Skeleton skeleton;
  double frame_time_s = 1.0 / 30.0;
  MotionMatrix values;

  int frame_count() const { return static_cast<int>(values.rows()); }
  int channel_count() const { return static_cast<int>(values.cols()); }
  double fps() const { return 1.0 / frame_time_s; }
};

}  // namespace restyle
