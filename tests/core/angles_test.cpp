// SPDX-License-Identifier: MIT
#include "restyle/core/angles.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace restyle {
namespace {

TEST(Angles, WrapIntoHalfOpenRange) {
  EXPECT_DOUBLE_EQ(wrap_deg(190.0), -170.0);
  EXPECT_DOUBLE_EQ(wrap_deg(-190.0), 170.0);
  EXPECT_DOUBLE_EQ(wrap_deg(180.0), -180.0);
  EXPECT_DOUBLE_EQ(wrap_deg(-180.0), -180.0);
  EXPECT_DOUBLE_EQ(wrap_deg(720.0 + 5.0), 5.0);
}

TEST(Angles, UnwrapTakesTheShortArcAcrossTheSeam) {
  std::vector<double> v = {170, 179, -179, -170, 175, 10};
  unwrap_deg(v.data(), static_cast<int>(v.size()));
  EXPECT_DOUBLE_EQ(v[2], 181.0);
  EXPECT_DOUBLE_EQ(v[3], 190.0);
  EXPECT_DOUBLE_EQ(v[4], 175.0);  // a jump of -15 stays as it is
  EXPECT_DOUBLE_EQ(v[5], 10.0);   // -165 is under half a turn
}

TEST(Angles, UnwrapWithStrideLeavesOtherColumnsAlone) {
  std::vector<double> v = {179, 1, -179, 2, -178, 3};
  unwrap_deg(v.data(), 3, 2);
  EXPECT_DOUBLE_EQ(v[2], 181.0);
  EXPECT_DOUBLE_EQ(v[4], 182.0);
  EXPECT_DOUBLE_EQ(v[3], 2.0);
}

TEST(Angles, CircularMeanAcrossTheSeam) {
  std::vector<double> a = {179, -179, 177, -177};
  EXPECT_NEAR(std::fabs(circular_mean_deg(a.data(), 4)), 180.0, 1e-9);
  std::vector<double> b = {10, 20, 30};
  EXPECT_NEAR(circular_mean_deg(b.data(), 3), 20.0, 1e-9);
}

TEST(Angles, CircularMeanOfOpposedAnglesFallsBack) {
  std::vector<double> a = {0, 180};
  EXPECT_DOUBLE_EQ(circular_mean_deg(a.data(), 2, 42.0), 42.0);
}

}  // namespace
}  // namespace restyle
