// SPDX-License-Identifier: MIT
#include "restyle/core/kinematics.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "restyle/core/angles.hpp"

namespace restyle {
namespace {

const int kOrders[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};

TEST(Euler, RoundTripsEveryAxisOrder) {
  for (const auto& axes : kOrders) {
    for (double a : {-170.0, -30.0, 10.0, 95.0}) {
      for (double b : {-80.0, -5.0, 40.0, 85.0}) {
        for (double c : {-120.0, 0.0, 60.0, 179.0}) {
          const Eigen::Vector3d in(a, b, c);
          const Eigen::Matrix3d r = matrix_from_euler(in, axes);
          const Eigen::Vector3d out = euler_from_matrix(r, axes, in);
          EXPECT_NEAR((matrix_from_euler(out, axes) - r).norm(), 0.0, 1e-9);
          // With the input as hint, the same branch comes back.
          EXPECT_NEAR((out - in).norm(), 0.0, 1e-6) << axes[0] << axes[1] << axes[2];
        }
      }
    }
  }
}

TEST(Euler, PicksTheSolutionNearestTheHint) {
  const int axes[3] = {2, 0, 1};
  const Eigen::Vector3d in(30, 20, -40);
  const Eigen::Matrix3d r = matrix_from_euler(in, axes);
  const Eigen::Vector3d alt(30 + 180, 180 - 20, -40 + 180);
  const Eigen::Vector3d out = euler_from_matrix(r, axes, alt);
  EXPECT_NEAR((out - alt).norm(), 0.0, 1e-6);
}

TEST(Euler, GimbalLockKeepsTheHintsFirstAngle) {
  const int axes[3] = {2, 0, 1};
  const Eigen::Vector3d in(25, 90, 10);
  const Eigen::Matrix3d r = matrix_from_euler(in, axes);
  const Eigen::Vector3d out = euler_from_matrix(r, axes, in);
  EXPECT_NEAR((matrix_from_euler(out, axes) - r).norm(), 0.0, 1e-6);
  EXPECT_NEAR(out[0], 25.0, 1e-6);
}

TEST(Kinematics, ForwardKinematicsHonoursEachJointsOrder) {
  Skeleton s;
  Joint root;
  root.name = "root";
  root.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                   Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  Joint child;
  child.name = "child";
  child.parent = 0;
  child.offset = Eigen::Vector3d(0, 10, 0);
  child.first_channel = 6;
  child.channels = {Channel::kXrotation, Channel::kZrotation, Channel::kYrotation};
  Joint tip;
  tip.name = "tip";
  tip.parent = 1;
  tip.offset = Eigen::Vector3d(5, 0, 0);
  tip.first_channel = 9;
  s.joints = {root, child, tip};
  double frame[9] = {1, 2, 3, 90, 0, 0, 0, 90, 0};
  const Pose p = forward_kinematics(s, frame);
  // Root turned 90 about Z maps the child's +Y offset onto -X.
  EXPECT_NEAR((p.position[1] - Eigen::Vector3d(1 - 10, 2, 3)).norm(), 0.0, 1e-9);
  // Child turned 90 about Z, under the root's 90: +X becomes -X overall.
  EXPECT_NEAR((p.position[2] - Eigen::Vector3d(1 - 10 - 5, 2, 3)).norm(), 0.0, 1e-9);
  // Each frame channel's kind, and a clear error past either end.
  EXPECT_EQ(s.channel_at(3), Channel::kZrotation);
  EXPECT_EQ(s.channel_at(7), Channel::kZrotation);
  EXPECT_EQ(s.channel_at(8), Channel::kYrotation);
  for (int c : {-1, 9, 1000}) {
    try {
      (void)s.channel_at(c);
      ADD_FAILURE() << "channel " << c << " was accepted";
    } catch (const std::out_of_range& e) {
      EXPECT_NE(std::string(e.what()).find("is not one of the skeleton's 9 channels"),
                std::string::npos)
          << e.what();
    }
  }
}

TEST(Heading, SplitKeepsTheRestIndependentOfHeading) {
  const int axes[3] = {2, 0, 1};
  const Eigen::Matrix3d body = matrix_from_euler(Eigen::Vector3d(88, -6, 3), axes);
  const Eigen::Vector3d forward(0, 0, 1);
  const HeadingSplit a = split_heading(body, 1, forward);
  for (double h : {0.0, 90.0, 180.0, -135.0}) {
    const HeadingSplit b = split_heading(rotation_about(1, h) * body, 1, forward);
    EXPECT_NEAR(wrap_deg(b.heading_deg - a.heading_deg - h), 0.0, 1e-9);
    EXPECT_NEAR((b.rest - a.rest).norm(), 0.0, 1e-9);
  }
  // Recomposition gives the global rotation back.
  EXPECT_NEAR((rotation_about(1, a.heading_deg) * a.rest - body).norm(), 0.0, 1e-12);
}

}  // namespace
}  // namespace restyle
