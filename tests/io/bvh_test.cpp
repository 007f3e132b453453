// SPDX-License-Identifier: MIT
#include "restyle/io/bvh.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "restyle/io/errors.hpp"
#include "support/test_support.hpp"

namespace restyle::io {
namespace {

namespace fs = std::filesystem;

// Line numbers are part of the tests below; keep the comments in step.
constexpr const char* kTiny =
    "HIERARCHY\n"                                                                 // 1
    "ROOT Hips\n"                                                                 // 2
    "{\n"                                                                         // 3
    "\tOFFSET 0 0 0\n"                                                            // 4
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"  // 5
    "\tJOINT Spine\n"                                                             // 6
    "\t{\n"                                                                       // 7
    "\t\tOFFSET 0 10.5 -2\n"                                                      // 8
    "\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n"                              // 9
    "\t\tEnd Site\n"                                                              // 10
    "\t\t{\n"                                                                     // 11
    "\t\t\tOFFSET 0 5 0\n"                                                        // 12
    "\t\t}\n"                                                                     // 13
    "\t}\n"                                                                       // 14
    "}\n"                                                                         // 15
    "MOTION\n"                                                                    // 16
    "Frames: 2\n"                                                                 // 17
    "Frame Time: 0.0333333\n"                                                     // 18
    "1 2 3 4 5 6 7 8 9\n"                                                         // 19
    "-1 -2 -3 -4 -5 -6 -7 -8 -9\n";                                               // 20

// `text` with the first `from` replaced by `to`; the test fails if absent.
std::string edit(const std::string& text, const std::string& from, const std::string& to) {
  size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the text";
  if (at == std::string::npos) return text;
  return text.substr(0, at) + to + text.substr(at + from.size());
}

// The first `lines` lines of `text`, keeping their newlines.
std::string first_lines(const std::string& text, int lines) {
  size_t at = 0;
  for (int i = 0; i < lines; ++i) at = text.find('\n', at) + 1;
  return text.substr(0, at);
}

testing::AssertionResult fails_with(const std::string& text, int line,
                                    const std::vector<std::string>& fragments) {
  try {
    parse_bvh(text, "bad.bvh");
  } catch (const FileError& e) {
    std::string what = e.what();
    if (e.path() != "bad.bvh" || e.line() != line)
      return testing::AssertionFailure() << "expected bad.bvh line " << line << ", got " << what;
    std::string prefix = "bad.bvh:" + std::to_string(line) + ": ";
    if (what.compare(0, prefix.size(), prefix) != 0)
      return testing::AssertionFailure()
             << "message does not start with " << prefix << ": " << what;
    for (const std::string& f : fragments)
      if (what.find(f) == std::string::npos)
        return testing::AssertionFailure() << "'" << f << "' not in: " << what;
    return testing::AssertionSuccess() << what;
  } catch (const std::exception& e) {
    return testing::AssertionFailure() << "not a FileError: " << e.what();
  }
  return testing::AssertionFailure() << "parsed without an error";
}

void expect_same_skeleton(const Skeleton& a, const Skeleton& b) {
  ASSERT_EQ(a.joints.size(), b.joints.size());
  EXPECT_EQ(a.length_unit, b.length_unit);
  EXPECT_EQ(a.up_axis, b.up_axis);
  for (size_t i = 0; i < a.joints.size(); ++i) {
    const Joint& x = a.joints[i];
    const Joint& y = b.joints[i];
    SCOPED_TRACE("joint " + x.name);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.parent, y.parent);
    EXPECT_EQ(x.offset, y.offset);  // offsets are written in shortest round-trip form: exact
    EXPECT_EQ(x.channels, y.channels);
    EXPECT_EQ(x.first_channel, y.first_channel);
    EXPECT_EQ(x.has_end_site, y.has_end_site);
    EXPECT_EQ(x.end_site, y.end_site);
    EXPECT_EQ(x.extra_end_sites, y.extra_end_sites);
  }
}

// read -> write -> read; returns the largest value difference.
double round_trip(const Motion& m, Motion* back) {
  *back = parse_bvh(format_bvh(m), "written.bvh");
  expect_same_skeleton(m.skeleton, back->skeleton);
  EXPECT_EQ(back->frame_time_s, m.frame_time_s);
  EXPECT_EQ(back->values.rows(), m.values.rows());
  EXPECT_EQ(back->values.cols(), m.values.cols());
  if (back->values.rows() != m.values.rows() || back->values.cols() != m.values.cols())
    return INFINITY;
  return m.values.rows() == 0 ? 0.0 : (back->values - m.values).cwiseAbs().maxCoeff();
}

std::vector<std::string> bvh_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ".bvh") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

// The Frames: value and the number of non-blank rows after Frame Time,
// counted without the parser so the parser is checked against the file.
std::pair<long, long> count_frames(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  long declared = -1, rows = 0;
  bool in_rows = false;
  while (std::getline(in, line)) {
    if (in_rows) {
      if (line.find_first_not_of(" \t\r") != std::string::npos) ++rows;
    } else if (line.rfind("Frames:", 0) == 0) {
      declared = std::stol(line.substr(7));
    } else if (line.rfind("Frame Time:", 0) == 0) {
      in_rows = true;
    }
  }
  return {declared, rows};
}

// ---- features

TEST(BvhRead, ParsesHierarchyChannelsEndSitesAndFrames) {
  Motion m = parse_bvh(kTiny, "tiny.bvh");
  const Skeleton& s = m.skeleton;
  ASSERT_EQ(s.joints.size(), 2u);
  EXPECT_EQ(s.joints[0].name, "Hips");
  EXPECT_EQ(s.joints[0].parent, -1);
  EXPECT_EQ(s.joints[0].offset, Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(s.joints[0].channels,
            (std::vector<Channel>{Channel::kXposition, Channel::kYposition, Channel::kZposition,
                                  Channel::kZrotation, Channel::kXrotation, Channel::kYrotation}));
  EXPECT_EQ(s.joints[0].first_channel, 0);
  EXPECT_FALSE(s.joints[0].has_end_site);
  EXPECT_EQ(s.joints[1].name, "Spine");
  EXPECT_EQ(s.joints[1].parent, 0);
  EXPECT_EQ(s.joints[1].offset, Eigen::Vector3d(0, 10.5, -2));
  EXPECT_EQ(s.joints[1].channels,
            (std::vector<Channel>{Channel::kZrotation, Channel::kYrotation, Channel::kXrotation}));
  EXPECT_EQ(s.joints[1].first_channel, 6);
  EXPECT_TRUE(s.joints[1].has_end_site);
  EXPECT_EQ(s.joints[1].end_site, Eigen::Vector3d(0, 5, 0));
  EXPECT_TRUE(s.joints[1].extra_end_sites.empty());
  EXPECT_EQ(s.up_axis, 1);
  EXPECT_EQ(s.length_unit, "cm");
  EXPECT_DOUBLE_EQ(m.frame_time_s, 0.0333333);
  ASSERT_EQ(m.frame_count(), 2);
  ASSERT_EQ(m.channel_count(), 9);
  for (int c = 0; c < 9; ++c) {
    EXPECT_EQ(m.values(0, c), c + 1);
    EXPECT_EQ(m.values(1, c), -(c + 1));
  }
}

TEST(BvhRead, KeepsEachJointsOwnChannelOrder) {
  // As in CMU files: a 6-channel root, then 3-channel joints whose Euler
  // orders differ within one file, and a joint with position channels only.
  const std::string text =
      "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n"
      " CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
      " JOINT A\n {\n  OFFSET 1 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
      "  JOINT B\n  {\n   OFFSET 0 1 0\n   CHANNELS 3 Zrotation Yrotation Xrotation\n"
      "   End Site\n   {\n    OFFSET 0 0 1\n   }\n  }\n }\n"
      " JOINT C\n {\n  OFFSET -1 0 0\n  CHANNELS 2 Yposition Xrotation\n"
      "  End Site\n  {\n   OFFSET 0 0 1\n  }\n }\n}\n"
      "MOTION\nFrames: 1\nFrame Time: 0.008333\n"
      "0 1 2 3 4 5 6 7 8 9 10 11 12 13\n";
  Motion m = parse_bvh(text, "cmu.bvh");
  const auto& j = m.skeleton.joints;
  ASSERT_EQ(j.size(), 4u);
  using C = Channel;
  EXPECT_EQ(j[1].channels, (std::vector<C>{C::kZrotation, C::kXrotation, C::kYrotation}));
  EXPECT_EQ(j[2].channels, (std::vector<C>{C::kZrotation, C::kYrotation, C::kXrotation}));
  EXPECT_EQ(j[3].channels, (std::vector<C>{C::kYposition, C::kXrotation}));
  EXPECT_EQ(j[2].parent, 1);
  EXPECT_EQ(j[3].parent, 0);
  EXPECT_EQ(j[1].first_channel, 6);
  EXPECT_EQ(j[2].first_channel, 9);
  EXPECT_EQ(j[3].first_channel, 12);
  EXPECT_EQ(m.values(0, 13), 13.0);
  EXPECT_EQ(m.skeleton.channel_at(10), C::kYrotation);
  Motion back;
  EXPECT_EQ(round_trip(m, &back), 0.0);
}

TEST(BvhRead, AcceptsCrlfTabsSpacesBlankLinesAndTrailingSpaces) {
  std::string text;
  for (char c : std::string(kTiny)) {
    if (c == '\n')
      text += "  \t\r\n";  // trailing blanks and CRLF on every line
    else if (c == '\t')
      text += "  ";  // spaces for indentation
    else
      text += c;
  }
  text = edit(text, "Frames: 2", "\n\r\nFrames:\t\t2");
  // "Frame  Time:" with two spaces is still the two tokens BVH means.
  text = edit(text, "Frame Time: 0.0333333", "Frame  Time:\t0.0333333");
  text = edit(text, "\r\n-1 -2", "\r\n\r\n   \r\n-1\t-2 ");
  text = "\r\n\n" + text + "\r\n\t\n";
  Motion want = parse_bvh(kTiny, "tiny.bvh");
  Motion got = parse_bvh(text, "messy.bvh");
  expect_same_skeleton(want.skeleton, got.skeleton);
  EXPECT_EQ(got.frame_time_s, want.frame_time_s);
  EXPECT_EQ(got.values, want.values);
}

TEST(BvhRead, ReadsScientificNotationAndSigns) {
  std::string text = edit(kTiny, "1 2 3 4 5 6 7 8 9", "1e-3 -2.5E+02 +3 4.0e0 .5 6E1 7 8 -0");
  text = edit(text, "OFFSET 0 10.5 -2", "OFFSET 0 1.05e1 -2E0");
  text = edit(text, "Frame Time: 0.0333333", "Frame Time: 3.33333e-2");
  Motion m = parse_bvh(text, "sci.bvh");
  EXPECT_EQ(m.values(0, 0), 1e-3);
  EXPECT_EQ(m.values(0, 1), -250.0);
  EXPECT_EQ(m.values(0, 2), 3.0);
  EXPECT_EQ(m.values(0, 3), 4.0);
  EXPECT_EQ(m.values(0, 4), 0.5);
  EXPECT_EQ(m.values(0, 5), 60.0);
  EXPECT_EQ(m.values(0, 8), 0.0);
  EXPECT_EQ(m.skeleton.joints[1].offset, Eigen::Vector3d(0, 10.5, -2));
  EXPECT_DOUBLE_EQ(m.frame_time_s, 0.0333333);
}

TEST(BvhRead, KeepsSeveralEndSitesUnderOneJoint) {
  std::string text = edit(kTiny, "\t\t\tOFFSET 0 5 0\n\t\t}\n",
                          "\t\t\tOFFSET 0 5 0\n\t\t}\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 1 2 3\n"
                          "\t\t}\n\n\t\tEnd Site {\n\t\t\tOFFSET -1 -2 -3\n\t\t}\n");
  Motion m = parse_bvh(text, "sites.bvh");
  const Joint& j = m.skeleton.joints[1];
  EXPECT_TRUE(j.has_end_site);
  EXPECT_EQ(j.end_site, Eigen::Vector3d(0, 5, 0));
  ASSERT_EQ(j.extra_end_sites.size(), 2u);
  EXPECT_EQ(j.extra_end_sites[0], Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(j.extra_end_sites[1], Eigen::Vector3d(-1, -2, -3));
  Motion back;
  EXPECT_EQ(round_trip(m, &back), 0.0);
}

TEST(BvhRead, AcceptsBraceOnTheHeaderLineAndNamesWithSpaces) {
  std::string text = edit(kTiny, "ROOT Hips\n{\n", "ROOT Hips {\n");
  text = edit(text, "JOINT Spine\n\t{\n", "JOINT Lower Spine\n\t{\n");
  Motion m = parse_bvh(text, "brace.bvh");
  ASSERT_EQ(m.skeleton.joints.size(), 2u);
  EXPECT_EQ(m.skeleton.joints[1].name, "Lower Spine");
  Motion back;
  EXPECT_EQ(round_trip(m, &back), 0.0);
}

TEST(BvhRead, AcceptsZeroFrames) {
  std::string text = first_lines(kTiny, 18);
  text = edit(text, "Frames: 2", "Frames: 0");
  Motion m = parse_bvh(text, "empty-motion.bvh");
  EXPECT_EQ(m.frame_count(), 0);
  EXPECT_EQ(m.channel_count(), 9);
}

TEST(BvhRead, ReadBvhNamesTheFileItCannotOpen) {
  try {
    read_bvh("/nonexistent/restyle/clip.bvh");
    FAIL() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), "/nonexistent/restyle/clip.bvh");
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos) << e.what();
  }
}

// ---- bad files: every one is a FileError with the line and the expectation

TEST(BvhReadErrors, EmptyFile) {
  EXPECT_TRUE(fails_with("", 1, {"empty file", "expected HIERARCHY"}));
  EXPECT_TRUE(fails_with(" \r\n\t\n\n", 1, {"empty file", "expected HIERARCHY"}));
}

TEST(BvhReadErrors, NotABvhFile) {
  EXPECT_TRUE(fails_with("\nhello world\n", 2, {"expected HIERARCHY", "'hello world'"}));
  EXPECT_TRUE(fails_with("HIERARCHY\nJOINT Hips\n", 2, {"expected ROOT"}));
}

TEST(BvhReadErrors, TruncatedInsideHierarchy) {
  EXPECT_TRUE(fails_with(first_lines(kTiny, 12), 12,
                         {"file ends inside HIERARCHY", "expected '}'", "End Site of joint 'Spine'",
                          "opened on line 10"}));
  EXPECT_TRUE(fails_with(
      first_lines(kTiny, 14), 14,
      {"file ends inside HIERARCHY", "expected '}' closing joint 'Hips'", "opened on line 2"}));
  EXPECT_TRUE(fails_with(first_lines(kTiny, 1), 1, {"expected ROOT"}));
  EXPECT_TRUE(fails_with(first_lines(kTiny, 15), 15, {"expected MOTION"}));
  EXPECT_TRUE(fails_with(first_lines(kTiny, 16), 16, {"expected 'Frames: N'"}));
  EXPECT_TRUE(fails_with(first_lines(kTiny, 17), 17, {"expected 'Frame Time: SECONDS'"}));
}

TEST(BvhReadErrors, TruncatedInsideMotionRows) {
  // Cut in the middle of the last row, without its newline.
  std::string cut = std::string(kTiny).substr(0, std::string(kTiny).size() - 13);
  EXPECT_TRUE(
      fails_with(cut, 20, {"frame 2 has 5 values, expected 9", "the file ends inside this row"}));
  // Cut after a whole row.
  EXPECT_TRUE(fails_with(first_lines(kTiny, 19), 19,
                         {"file ends after 1 frames", "'Frames: 2' on line 17"}));
}

TEST(BvhReadErrors, FramesCountDisagreesWithRows) {
  EXPECT_TRUE(fails_with(edit(kTiny, "Frames: 2", "Frames: 3"), 20,
                         {"file ends after 2 frames", "'Frames: 3' on line 17", "declares 3"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "Frames: 2", "Frames: 1"), 20,
                         {"more rows than 'Frames: 1' on line 17"}));
  // A huge count must not allocate what the file could never fill.
  EXPECT_TRUE(fails_with(edit(kTiny, "Frames: 2", "Frames: 900000000000"), 20,
                         {"file ends after 2 frames"}));
  EXPECT_TRUE(
      fails_with(edit(kTiny, "Frames: 2", "Frames: two"), 17, {"expected a frame count", "'two'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "Frames: 2", "Frames: -2"), 17, {"expected a frame count"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "Frames: 2", "Frames: 2.5"), 17, {"expected a frame count"}));
}

TEST(BvhReadErrors, RowWithTheWrongNumberOfValues) {
  EXPECT_TRUE(fails_with(edit(kTiny, "1 2 3 4 5 6 7 8 9", "1 2 3 4 5 6 7 8"), 19,
                         {"frame 1 has 8 values, expected 9"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "-7 -8 -9", "-7 -8 -9 -10"), 20,
                         {"frame 2 has 10 values, expected 9"}));
}

TEST(BvhReadErrors, NonNumericToken) {
  EXPECT_TRUE(fails_with(edit(kTiny, "1 2 3 4", "1 2 x3 4"), 19,
                         {"expected a number", "frame 1, value 3", "'x3'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "-1 -2", "-1 -2abc"), 20, {"expected a number", "'-2abc'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "-1 -2", "-1 1,5"), 20, {"'1,5'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "OFFSET 0 10.5", "OFFSET 0 ten"), 8,
                         {"expected an OFFSET number", "'ten'"}));
  EXPECT_TRUE(
      fails_with(edit(kTiny, "-1 -2", "-1 1e999"), 20, {"expected a number", "out of range"}));
}

TEST(BvhReadErrors, NanOrInfiniteValue) {
  for (const char* bad : {"nan", "NaN", "inf", "-Infinity", "nan(0x1)"}) {
    SCOPED_TRACE(bad);
    EXPECT_TRUE(fails_with(edit(kTiny, "1 2 3", std::string("1 ") + bad + " 3"), 19,
                           {"expected a number", "NaN or infinite"}));
  }
  EXPECT_TRUE(fails_with(edit(kTiny, "OFFSET 0 10.5", "OFFSET 0 inf"), 8, {"NaN or infinite"}));
  EXPECT_TRUE(
      fails_with(edit(kTiny, "Frame Time: 0.0333333", "Frame Time: nan"), 18, {"NaN or infinite"}));
}

TEST(BvhReadErrors, UnknownChannelName) {
  EXPECT_TRUE(fails_with(edit(kTiny, "CHANNELS 3 Zrotation", "CHANNELS 3 Zrot"), 9,
                         {"unknown channel name 'Zrot'", "expected Xposition"}));
  EXPECT_TRUE(
      fails_with(edit(kTiny, "CHANNELS 3 Zrotation Yrotation", "CHANNELS 3 Zrotation Zrotation"), 9,
                 {"channel Zrotation listed twice"}));
}

TEST(BvhReadErrors, ChannelsCountDisagreesWithNames) {
  EXPECT_TRUE(fails_with(edit(kTiny, "CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), 9,
                         {"CHANNELS says 4 but lists 3 channel names"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "CHANNELS 3 Zrotation", "CHANNELS 2 Zrotation"), 9,
                         {"CHANNELS says 2 but lists 3 channel names"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "CHANNELS 3 Zrotation", "CHANNELS three Zrotation"), 9,
                         {"expected a channel count"}));
}

TEST(BvhReadErrors, SecondRoot) {
  std::string two_roots = edit(kTiny, "}\nMOTION", "}\nROOT Other\n{\n}\nMOTION");
  EXPECT_TRUE(
      fails_with(two_roots, 16, {"a second ROOT 'Other'", "restyle reads one skeleton per file"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "\tJOINT Spine", "\tROOT Spine"), 6,
                         {"a second ROOT", "restyle reads one skeleton per file"}));
}

TEST(BvhReadErrors, MissingBraces) {
  EXPECT_TRUE(fails_with(edit(kTiny, "JOINT Spine\n\t{\n", "JOINT Spine\n"), 7,
                         {"expected '{' after the header of joint 'Spine' on line 6", "'OFFSET"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "ROOT Hips\n{\n", "ROOT Hips\n"), 3, {"expected '{'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "\t}\n}\n", "\t}\n"), 15,
                         {"expected '}' closing joint 'Hips' (opened on line 2) before MOTION"}));
  // A lost '}' shows where the blocks run out: here the End Site takes the
  // joint's brace, the joint the root's, and MOTION meets an open root.
  EXPECT_TRUE(fails_with(edit(kTiny, "\t\t\tOFFSET 0 5 0\n\t\t}\n", "\t\t\tOFFSET 0 5 0\n"), 15,
                         {"expected '}' closing joint 'Hips'"}));
  EXPECT_TRUE(
      fails_with(edit(kTiny, "\t\t\tOFFSET 0 5 0\n", "\t\t\tOFFSET 0 5 0\n\t\t\tCHANNELS 0\n"), 13,
                 {"expected OFFSET or '}' in the End Site of joint 'Spine'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "}\nMOTION", "}\n}\nMOTION"), 16,
                         {"an extra '}'", "expected MOTION"}));
}

TEST(BvhReadErrors, MissingOrRepeatedOffsetAndChannels) {
  EXPECT_TRUE(fails_with(edit(kTiny, "\t\tOFFSET 0 10.5 -2\n", ""), 13,
                         {"expected OFFSET in joint 'Spine' (opened on line 6)"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n", ""), 13,
                         {"expected CHANNELS in joint 'Spine'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "OFFSET 0 10.5 -2", "OFFSET 0 10.5"), 8,
                         {"OFFSET needs 3 numbers, found 2"}));
  EXPECT_TRUE(
      fails_with(edit(kTiny, "\t\tOFFSET 0 10.5 -2\n", "\t\tOFFSET 0 1 2\n\t\tOFFSET 0 1 2\n"), 9,
                 {"a second OFFSET"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "\t\tEnd Site\n", "\t\tBogus\n"), 10,
                         {"expected OFFSET, CHANNELS, JOINT, End Site or '}'", "'Bogus'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "JOINT Spine", "JOINT"), 6, {"expected a joint name"}));
}

TEST(BvhReadErrors, FrameTimeNotPositive) {
  EXPECT_TRUE(fails_with(edit(kTiny, "Frame Time: 0.0333333", "Frame Time: -0.1"), 18,
                         {"expected a positive frame time", "'-0.1'"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "Frame Time: 0.0333333", "Frame Time: 0"), 18,
                         {"expected a positive frame time"}));
  EXPECT_TRUE(fails_with(edit(kTiny, "Frame Time: 0.0333333", "Frame Time: fast"), 18,
                         {"expected a frame time in seconds", "'fast'"}));
}

TEST(BvhReadErrors, DuplicateJointNames) {
  EXPECT_TRUE(fails_with(edit(kTiny, "JOINT Spine", "JOINT Hips"), 6,
                         {"duplicate joint name 'Hips' (first on line 2)"}));
}

TEST(BvhReadErrors, MotionWithoutChannels) {
  const std::string text =
      "HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 0\n}\nMOTION\nFrames: 0\nFrame Time: 1\n";
  EXPECT_TRUE(fails_with(text, 7, {"without any channels"}));
}

// ---- writing

TEST(BvhWrite, WritesTheHierarchyWithTabsAndTheFrames) {
  const std::string want =
      "HIERARCHY\n"
      "ROOT Hips\n"
      "{\n"
      "\tOFFSET 0 0 0\n"
      "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      "\tJOINT Spine\n"
      "\t{\n"
      "\t\tOFFSET 0 10.5 -2\n"
      "\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
      "\t\tEnd Site\n"
      "\t\t{\n"
      "\t\t\tOFFSET 0 5 0\n"
      "\t\t}\n"
      "\t}\n"
      "}\n"
      "MOTION\n"
      "Frames:\t2\n"
      "Frame Time:\t0.0333333\n"
      "1 2 3 4 5 6 7 8 9\n"
      "-1 -2 -3 -4 -5 -6 -7 -8 -9\n";
  EXPECT_EQ(format_bvh(parse_bvh(kTiny, "tiny.bvh")), want);
}

TEST(BvhWrite, KeepsValuesWithin5e7AndFrameTimeExactly) {
  Motion m = parse_bvh(kTiny, "tiny.bvh");
  m.frame_time_s = 1.0 / 120.0;
  for (int c = 0; c < 9; ++c) m.values(0, c) = std::sqrt(2.0) * 100.0 * (c - 4) / 3.0;
  m.values(1, 0) = -1e-9;      // rounds to zero: written as "0", not "-0"
  m.values(1, 1) = 123456.25;  // large values keep their integer digits
  m.values(1, 2) = 179.9999999;
  std::string text = format_bvh(m);
  EXPECT_NE(text.find("Frame Time:\t0.008333333333333333\n"), std::string::npos) << text;
  EXPECT_NE(text.find("\n0 123456.25 180 "), std::string::npos) << text;
  Motion back;
  EXPECT_LE(round_trip(m, &back), 5e-7 + 1e-12);
  EXPECT_NEAR(back.frame_time_s, m.frame_time_s, 1e-9 * m.frame_time_s);
}

// A hand-built skeleton whose frame columns are not in joint order: the
// root's two channels are columns 1 and 2, its child's column 0.
Skeleton columns_out_of_joint_order() {
  Joint root;
  root.name = "root";
  root.channels = {Channel::kXposition, Channel::kZrotation};
  root.first_channel = 1;
  Joint child;
  child.name = "child";
  child.parent = 0;
  child.offset = Eigen::Vector3d(1, 2, 3);
  child.channels = {Channel::kYrotation};
  child.first_channel = 0;
  child.has_end_site = true;
  Skeleton s;
  s.joints = {root, child};
  return s;
}

TEST(BvhWrite, WritesJointsDepthFirstWhateverTheirChannelColumns) {
  // The file must list the columns in hierarchy order and read back to the same values.
  Motion m;
  m.skeleton = columns_out_of_joint_order();
  m.values.resize(1, 3);
  m.values << 30, 10, 20;
  Motion back = parse_bvh(format_bvh(m), "w.bvh");
  ASSERT_EQ(back.channel_count(), 3);
  EXPECT_EQ(back.values(0, 0), 10);
  EXPECT_EQ(back.values(0, 1), 20);
  EXPECT_EQ(back.values(0, 2), 30);
  EXPECT_EQ(back.skeleton.joints[1].first_channel, 2);
}

TEST(BvhWrite, RejectsMotionsBvhCannotHold) {
  const Motion good = parse_bvh(kTiny, "tiny.bvh");
  auto rejects = [](const Motion& m, const std::string& fragment) -> testing::AssertionResult {
    try {
      format_bvh(m);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what()).find(fragment) != std::string::npos
                 ? testing::AssertionSuccess()
                 : testing::AssertionFailure() << e.what();
    }
    return testing::AssertionFailure() << "no error";
  };
  Motion m = good;
  m.values(1, 3) = NAN;
  EXPECT_TRUE(rejects(m, "NaN or infinite"));
  m = good;
  m.frame_time_s = 0;
  EXPECT_TRUE(rejects(m, "frame time must be positive"));
  m = good;
  m.skeleton.joints[1].parent = -1;
  EXPECT_TRUE(rejects(m, "second root"));
  m = good;
  m.skeleton.joints[1].name = "Hips";
  EXPECT_TRUE(rejects(m, "duplicate joint name"));
  m = good;
  m.skeleton.joints[1].name = "two\nlines";
  EXPECT_TRUE(rejects(m, "name that BVH cannot hold"));
  m = good;
  m.values.conservativeResize(2, 8);
  EXPECT_TRUE(rejects(m, "columns"));
  m = good;
  m.skeleton.joints[1].first_channel = 5;
  EXPECT_TRUE(rejects(m, "columns"));
}

TEST(BvhWrite, WritesAFileThatReadsBack) {
  const std::string dir = test::temp_dir("bvh-write");
  const std::string path = dir + "/out.bvh";
  Motion m = parse_bvh(kTiny, "tiny.bvh");
  write_bvh(path, m);
  Motion back = read_bvh(path);
  expect_same_skeleton(m.skeleton, back.skeleton);
  EXPECT_EQ(back.values, m.values);
  fs::remove_all(dir);
}

TEST(BvhWrite, FailedWriteLeavesNoFileAndNoTempFile) {
  const std::string dir = test::temp_dir("bvh-fail");
  Motion m = parse_bvh(kTiny, "tiny.bvh");

  // Into a folder that does not exist.
  const std::string missing = dir + "/no-such-folder/out.bvh";
  EXPECT_THROW(write_bvh(missing, m), FileError);
  EXPECT_FALSE(fs::exists(dir + "/no-such-folder"));

  // An invalid motion: a FileError naming the path, and nothing written.
  Motion bad = m;
  bad.values(0, 0) = INFINITY;
  const std::string path = dir + "/out.bvh";
  try {
    write_bvh(path, bad);
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_NE(std::string(e.what()).find("NaN or infinite"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(dir)) << "something was left in " << dir;

  // Over an existing file: the old content stays whole.
  write_bvh(path, m);
  const std::string before = read_file(path);
  EXPECT_THROW(write_bvh(path, bad), FileError);
  EXPECT_EQ(read_file(path), before);
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1) << "a temporary file was left in " << dir;
  fs::remove_all(dir);
}

// Existing::kKeep: a file that exists is never written over, even by a
// writer that finds the name taken between its look and its rename; the new
// file takes the next free number. kReplace replaces.
TEST(BvhWrite, KeepGivesAnExistingNameToNoOtherFile) {
  EXPECT_EQ(numbered_path("takes/walk.bvh", 2), "takes/walk-2.bvh");
  EXPECT_EQ(numbered_path("walk", 12), "walk-12");
  EXPECT_EQ(numbered_path("/t/a.bvh.rsrec", 3), "/t/a.bvh-3.rsrec");
  const std::string dir = test::temp_dir("bvh-keep");
  const std::string path = dir + "/take.bvh";
  Motion first = parse_bvh(kTiny, "tiny.bvh");
  Motion second = first;
  second.values(0, 0) += 1.0;
  EXPECT_EQ(write_bvh(path, first, Existing::kKeep), path);
  const std::string first_bytes = read_file(path);
  EXPECT_EQ(write_bvh(path, second, Existing::kKeep), dir + "/take-2.bvh");
  EXPECT_EQ(write_bvh(path, second, Existing::kKeep), dir + "/take-3.bvh");
  EXPECT_EQ(read_file(path), first_bytes);
  EXPECT_NE(read_file(dir + "/take-2.bvh"), first_bytes);
  // A name taken by someone else between the numbers: skipped.
  std::ofstream(dir + "/take-4.bvh") << "not ours";
  EXPECT_EQ(write_bvh(path, second, Existing::kKeep), dir + "/take-5.bvh");
  EXPECT_EQ(read_file(dir + "/take-4.bvh"), "not ours");
  EXPECT_EQ(write_bvh(path, second), path);
  EXPECT_EQ(read_file(path), read_file(dir + "/take-2.bvh"));
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 5) << "a temporary file was left in " << dir;
}

// ---- BvhWriter: a BVH a frame at a time

// kTiny's skeleton with `frames` rows of awkward values (float, as a stream
// carries them), each row `i` repeated `repeats(i)` more times after it.
struct StreamedTake {
  Motion motion;                           // what format_bvh is given: the rows, held ones too
  std::vector<std::vector<float>> frames;  // what the writer is given
  std::vector<int> repeats;
};
StreamedTake streamed_take(int frames, int hold_every) {
  StreamedTake t;
  t.motion = parse_bvh(kTiny, "tiny.bvh");
  const int channels = t.motion.channel_count();
  std::vector<std::vector<float>> rows;
  for (int i = 0; i < frames; ++i) {
    std::vector<float> f(static_cast<size_t>(channels));
    for (int c = 0; c < channels; ++c)
      f[static_cast<size_t>(c)] = static_cast<float>(std::sin(0.37 * i + c) * 123.456789 * (c + 1));
    const int repeat = hold_every > 0 && i % hold_every == hold_every - 1 ? 3 : 0;
    t.frames.push_back(f);
    t.repeats.push_back(repeat);
    for (int k = 0; k <= repeat; ++k) rows.push_back(f);
  }
  t.motion.values.resize(static_cast<Eigen::Index>(rows.size()), channels);
  for (size_t r = 0; r < rows.size(); ++r)
    for (int c = 0; c < channels; ++c)
      t.motion.values(static_cast<Eigen::Index>(r), c) = rows[r][static_cast<size_t>(c)];
  t.motion.frame_time_s = 1.0 / 120;
  return t;
}

std::string write_streamed(BvhWriter& w, const StreamedTake& t) {
  for (size_t i = 0; i < t.frames.size(); ++i) {
    EXPECT_TRUE(w.add(t.frames[i].data()));
    w.repeat(static_cast<std::uint64_t>(t.repeats[i]));
  }
  EXPECT_EQ(w.rows(), static_cast<std::uint64_t>(t.motion.frame_count()));
  return w.finish(t.motion.frame_time_s);
}

int entries(const std::string& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

// Rows spooled as they come (several spool writes: ~900 KB of rows) and held
// rows make the file format_bvh makes of the whole take, byte for byte; while
// the take goes on nothing is seen in the folder, and after, the file alone.
TEST(BvhWriter, WritesTheBytesFormatBvhWrites) {
  const std::string dir = test::temp_dir("bvh-writer");
  const StreamedTake t = streamed_take(8000, 97);
  const std::string path = dir + "/take.bvh";
  {
    BvhWriter w(path, t.motion.skeleton);
    for (size_t i = 0; i < t.frames.size() / 2; ++i) ASSERT_TRUE(w.add(t.frames[i].data()));
    EXPECT_EQ(entries(dir), 0) << "the spool has a name in " << dir;
  }  // a writer dropped unfinished leaves nothing
  EXPECT_EQ(entries(dir), 0);
  BvhWriter w(path, t.motion.skeleton);
  EXPECT_EQ(write_streamed(w, t), path);
  EXPECT_EQ(w.spool_error(), 0);
  EXPECT_EQ(read_file(path), format_bvh(t.motion));
  EXPECT_EQ(entries(dir), 1);
  EXPECT_THROW(w.finish(0.01), FileError);  // once only

  // Columns out of joint order: a row lists them in the hierarchy's order.
  Motion m;
  m.skeleton = columns_out_of_joint_order();
  m.values.resize(2, 3);
  m.values << 30.25, 10.5, -20, 1, 2, 3;
  m.frame_time_s = 0.05;
  BvhWriter w2(dir + "/columns.bvh", m.skeleton);
  for (int r = 0; r < 2; ++r) {
    const float row[3] = {static_cast<float>(m.values(r, 0)), static_cast<float>(m.values(r, 1)),
                          static_cast<float>(m.values(r, 2))};
    ASSERT_TRUE(w2.add(row));
  }
  EXPECT_EQ(w2.finish(m.frame_time_s, Existing::kKeep), dir + "/columns.bvh");
  EXPECT_EQ(read_file(dir + "/columns.bvh"), format_bvh(m));
  // A second take under that name keeps the first, as write_bvh does.
  const std::string first = read_file(dir + "/columns.bvh");
  BvhWriter w3(dir + "/columns.bvh", m.skeleton);
  const float row[3] = {1, 2, 3};
  ASSERT_TRUE(w3.add(row));
  EXPECT_EQ(w3.finish(m.frame_time_s, Existing::kKeep), dir + "/columns-2.bvh");
  EXPECT_EQ(read_file(dir + "/columns.bvh"), first);
  fs::remove_all(dir);
}

// What format_bvh refuses, the writer refuses: a skeleton when it is made, a
// frame with a NaN or an infinity (the row is left out, the take goes on), a
// frame time at the end (nothing is left behind, nothing given up).
TEST(BvhWriter, RefusesWhatABvhCannotHold) {
  const std::string dir = test::temp_dir("bvh-writer-bad");
  const StreamedTake t = streamed_take(10, 0);
  Skeleton twice = t.motion.skeleton;
  twice.joints[1].name = "Hips";
  try {
    BvhWriter w(dir + "/a.bvh", twice);
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), dir + "/a.bvh");
    EXPECT_NE(std::string(e.what()).find("duplicate joint name"), std::string::npos) << e.what();
  }
  {
    // No spool can be made: the rows are held, and the file fails at the end.
    BvhWriter w(dir + "/no-such-folder/a.bvh", t.motion.skeleton);
    EXPECT_EQ(w.spool_error(), ENOENT);
    ASSERT_TRUE(w.add(t.frames[0].data()));
    try {
      w.finish(0.01);
      ADD_FAILURE() << "no error";
    } catch (const FileError& e) {
      EXPECT_EQ(e.path(), dir + "/no-such-folder/a.bvh");
      EXPECT_NE(std::string(e.what()).find("No such file or directory"), std::string::npos)
          << e.what();
    }
  }
  BvhWriter w(dir + "/a.bvh", t.motion.skeleton);
  ASSERT_TRUE(w.add(t.frames[0].data()));
  for (const float bad : {NAN, INFINITY, -INFINITY}) {
    std::vector<float> f = t.frames[1];
    f[4] = bad;
    EXPECT_FALSE(w.add(f.data()));
  }
  EXPECT_EQ(w.rows(), 1u);
  try {
    w.finish(0);
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("frame time must be positive"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(entries(dir), 0);
  // The refused frame time gave nothing up: with a good one the file is made.
  EXPECT_EQ(w.finish(0.01), dir + "/a.bvh");
  EXPECT_EQ(read_bvh(dir + "/a.bvh").frame_count(), 1);
  fs::remove_all(dir);
}

// A spool that cannot be written (a file size limit stands in for a full
// disk; SIGXFSZ ignored, so writes past it fail with EFBIG) costs memory, not
// rows: when room comes back, the file is whole. When it does not, finish
// throws and leaves nothing.
TEST(BvhWriter, AFullSpoolCostsMemoryNotRows) {
  const std::string dir = test::temp_dir("bvh-writer-full");
  const StreamedTake t = streamed_take(4000, 50);
  test::FileSizeLimit limit;
  BvhWriter w(dir + "/a.bvh", t.motion.skeleton);
  BvhWriter never(dir + "/b.bvh", t.motion.skeleton);
  ASSERT_TRUE(limit.set(100 * 1024 + 3));  // inside a row, after one spool write
  for (size_t i = 0; i < t.frames.size(); ++i) {
    ASSERT_TRUE(w.add(t.frames[i].data()));
    w.repeat(static_cast<std::uint64_t>(t.repeats[i]));
    ASSERT_TRUE(never.add(t.frames[i].data()));
  }
  const int spool_error = w.spool_error();
  EXPECT_THROW(never.finish(0.01), FileError);
  const int left_after_failure = entries(dir);
  ASSERT_TRUE(limit.lift());
  EXPECT_EQ(spool_error, EFBIG);
  EXPECT_EQ(left_after_failure, 0);
  EXPECT_EQ(w.finish(t.motion.frame_time_s), dir + "/a.bvh");
  EXPECT_EQ(read_file(dir + "/a.bvh"), format_bvh(t.motion));
  fs::remove_all(dir);
}

// ---- real data

TEST(BvhRealData, BandaiFactsAndRoundTripOfEveryFile) {
  RESTYLE_REQUIRE_DATA(dir, "bandai-2");
  const std::vector<std::string> files = bvh_files(dir);
  ASSERT_EQ(files.size(), 84u);
  double bytes = 0.0, seconds = 0.0;
  std::uint64_t layout = 0;
  for (const std::string& f : files) {
    SCOPED_TRACE(f);
    const std::string text = read_file(f);
    auto t0 = std::chrono::steady_clock::now();
    Motion m = parse_bvh(text, f);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    bytes += static_cast<double>(text.size());

    const Skeleton& s = m.skeleton;
    ASSERT_EQ(s.joints.size(), 22u);
    EXPECT_EQ(s.joints[0].name, "joint_Root");
    EXPECT_EQ(s.joints[0].parent, -1);
    EXPECT_EQ(s.find_joint("Hips"), 1);
    for (const Joint& j : s.joints)
      EXPECT_EQ(j.channels, (std::vector<Channel>{Channel::kXposition, Channel::kYposition,
                                                  Channel::kZposition, Channel::kZrotation,
                                                  Channel::kXrotation, Channel::kYrotation}))
          << j.name;
    EXPECT_EQ(m.channel_count(), 132);
    // One performer, one skeleton: every take has the same names, parents, channels.
    if (layout == 0) layout = s.layout_id();
    EXPECT_EQ(s.layout_id(), layout);
    EXPECT_DOUBLE_EQ(m.frame_time_s, 0.0333333);
    auto [declared, rows] = count_frames(text);
    EXPECT_EQ(m.frame_count(), declared);
    EXPECT_EQ(m.frame_count(), rows);
    EXPECT_GT(m.frame_count(), 30);

    Motion back;
    EXPECT_LE(round_trip(m, &back), 1e-4);
    // Bandai rows are written with 6 decimals, so the values survive exactly.
    EXPECT_EQ(back.values, m.values);
  }
  std::cout << "[ bvh      ] parsed " << files.size() << " Bandai files, " << bytes / 1e6
            << " MB, at " << bytes / 1e6 / seconds << " MB/s\n";
}

TEST(BvhRealData, XiaCmuFactsAndRoundTripOfEveryFile) {
  RESTYLE_REQUIRE_DATA(dir, "xia-test");
  const std::vector<std::string> files = bvh_files(dir);
  ASSERT_EQ(files.size(), 9u);
  for (const std::string& f : files) {
    SCOPED_TRACE(f);
    Motion m = read_bvh(f);
    const Skeleton& s = m.skeleton;
    ASSERT_EQ(s.joints.size(), 31u);
    EXPECT_EQ(s.joints[0].name, "Hips");
    EXPECT_EQ(s.joints[0].channels.size(), 6u);
    for (size_t i = 1; i < s.joints.size(); ++i)
      EXPECT_EQ(
          s.joints[i].channels,
          (std::vector<Channel>{Channel::kZrotation, Channel::kYrotation, Channel::kXrotation}))
          << s.joints[i].name;
    EXPECT_EQ(m.channel_count(), 6 + 30 * 3);
    EXPECT_DOUBLE_EQ(m.frame_time_s, 0.008333);
    auto [declared, rows] = count_frames(read_file(f));
    EXPECT_EQ(m.frame_count(), declared);
    EXPECT_EQ(m.frame_count(), rows);

    const std::string dir_out = test::temp_dir("bvh-xia");
    const std::string out = dir_out + "/out.bvh";
    write_bvh(out, m);
    Motion back = read_bvh(out);
    expect_same_skeleton(s, back.skeleton);
    EXPECT_EQ(back.frame_time_s, m.frame_time_s);
    ASSERT_EQ(back.values.rows(), m.values.rows());
    EXPECT_LE((back.values - m.values).cwiseAbs().maxCoeff(), 1e-4);
    fs::remove_all(dir_out);
  }
}

}  // namespace
}  // namespace restyle::io
