// SPDX-License-Identifier: MIT
// Regressions for what the fuzz targets (fuzz/) found; one test per finding.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "daemon/live_fixture.hpp"
#include "restyle/daemon/daemon.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/io/stream.hpp"
#include "support/test_support.hpp"

namespace restyle {
namespace {

std::string one_joint_bvh(const std::string& name) {
  return "HIERARCHY\nROOT " + name +
         "\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Zrotation Xrotation Yrotation\n"
         "\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n"
         "1 2 3\n";
}

// fuzz_bvh: a joint name with a carriage return (or a brace) inside parsed,
// but format_bvh refused to write it back. The parser now refuses it, naming
// the line.
TEST(FuzzRegression, BvhJointNameWithACarriageReturnOrABraceIsRefused) {
  EXPECT_NO_THROW(io::parse_bvh(one_joint_bvh("Hips Left"), "ok.bvh"));
  for (const std::string name : {"Hi\r\rps", "Hi{ps", "Hips}", "a { b"}) {
    SCOPED_TRACE(name);
    try {
      io::parse_bvh(one_joint_bvh(name), "bad.bvh");
      ADD_FAILURE() << "accepted";
    } catch (const io::FileError& e) {
      EXPECT_EQ(e.line(), 2);
      EXPECT_NE(std::string(e.what()).find("carriage return or a brace"), std::string::npos)
          << e.what();
    }
  }
  // What parses writes back and reads again.
  const Motion m = io::parse_bvh(one_joint_bvh("Hips\tLeft"), "tab.bvh");
  EXPECT_EQ(io::parse_bvh(io::format_bvh(m), "again.bvh").skeleton.joints[0].name, "Hips\tLeft");
}

// fuzz_stream: every skeleton (or frame) whose string fields are not UTF-8
// made libprotobuf print a line on stderr, unlimited: a source could flood
// restyled's log. The daemon counts them (undecodable_*) and now sends
// protobuf's lines to its debug level.
TEST(FuzzRegression, InvalidUtf8FromTheWireDoesNotFloodStderr) {
  const std::string dir = test::temp_dir("fuzz-regression");
  const StyleLibrary& lib = live_test::walk_library();
  daemon::DaemonConfig c;
  c.model_path = live_test::write_walk_library("fuzz-regression");
  c.sub_endpoints = {"inproc://fuzz-regression-in"};
  c.pub_endpoint = "inproc://fuzz-regression-out";
  c.control_endpoint = "inproc://fuzz-regression-control";
  daemon::Daemon d(c);
  v1::SkeletonUpdate u;
  u.set_subject("alice");
  io::skeleton_to_proto(lib.skeleton, u.mutable_skeleton());
  u.mutable_skeleton()->mutable_joints(1)->set_name("Hips");
  std::string bytes = u.SerializeAsString();
  const std::size_t at = bytes.find("Hips");
  ASSERT_NE(at, std::string::npos);
  bytes[at + 1] = '\xff';  // not UTF-8

  std::fflush(stderr);
  const std::string err_path = dir + "/stderr.txt";
  const int saved = ::dup(2);
  FILE* f = std::fopen(err_path.c_str(), "w");
  ASSERT_NE(f, nullptr);
  ::dup2(::fileno(f), 2);
  for (int i = 0; i < 100; ++i) d.handle_input(io::skeleton_topic("alice"), bytes);
  std::fflush(stderr);
  ::dup2(saved, 2);
  ::close(saved);
  std::fclose(f);
  std::ifstream in(err_path);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str().find("libprotobuf"), std::string::npos) << ss.str().substr(0, 400);

  v1::ControlRequest req;
  req.mutable_stats();
  v1::ControlReply reply;
  ASSERT_TRUE(reply.ParseFromString(d.handle_control(req.SerializeAsString())));
  std::uint64_t undecodable = 0;
  for (const auto& rc : reply.stats().dropped())
    if (rc.reason() == "undecodable_skeleton") undecodable = rc.count();
  EXPECT_EQ(undecodable, 100u);
}

// fuzz_recording (stop 30, in CI): once stream subjects had to be UTF-8, a
// recording's header was read with the old byte rule but written with the
// new one, so a salvaged take whose subject is not UTF-8 could not be
// written back (repaired). Recordings keep the byte rule both ways.
TEST(FuzzRegression, ARecordingsSubjectThatIsNotUtf8IsReadAndWrittenBack) {
  io::Recording r;
  r.subject = "\xff\xfe-take";
  const std::string bytes = io::encode_recording(r, "old.rsrec");
  const io::SalvagedRecording salvaged = io::salvage_recording(bytes, "old.rsrec");
  EXPECT_EQ(salvaged.recording.subject, r.subject);
  EXPECT_EQ(io::encode_recording(salvaged.recording, "again.rsrec"), bytes);
  EXPECT_EQ(io::decode_recording(bytes, "old.rsrec").subject, r.subject);
  // What a file may not hold at all is still refused.
  for (const std::string& bad : {std::string(), std::string("a/b"), std::string("a\0b", 3),
                                 std::string(io::kMaxSubjectBytes + 1, 'a')}) {
    r.subject = bad;
    EXPECT_THROW((void)io::encode_recording(r, "bad.rsrec"), io::FileError) << bad.size();
  }
}

}  // namespace
}  // namespace restyle
