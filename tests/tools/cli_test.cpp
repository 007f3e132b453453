// SPDX-License-Identifier: MIT
// The restyle CLI end to end on synthetic clips: train, apply, inspect, and
// bad files that must give one error and leave no output behind.
#include "restyle/tools/cli.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "restyle/io/bvh.hpp"
#include "support/test_support.hpp"

namespace restyle::tools {
namespace {

int cli(std::vector<std::string> args) {
  args.insert(args.begin(), "restyle");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  return run_cli(static_cast<int>(argv.size()), argv.data());
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::temp_dir("cli");
    ASSERT_EQ(cli({"synth", "--style", "normal", "--heading", "0", "-o", path("b1.bvh")}), 0);
    ASSERT_EQ(cli({"synth", "--style", "normal", "--heading", "180", "--phase", "0.4", "-o",
                   path("b2.bvh")}),
              0);
    ASSERT_EQ(cli({"synth", "--style", "elderly", "--phase", "0.2", "-o", path("t1.bvh")}), 0);
    ASSERT_EQ(
        cli({"train", "--action", "walk", "--from", "normal", "--to", "elderly", "--base",
             path("b1.bvh"), path("b2.bvh"), "--target", path("t1.bvh"), "-o", path("lib.rslib")}),
        0);
  }
  std::string path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

TEST_F(Cli, ApplyKeepsHierarchyFramesAndRoot) {
  ASSERT_EQ(cli({"synth", "--style", "normal", "--tempo", "1.2", "--heading", "180", "-o",
                 path("in.bvh")}),
            0);
  for (const char* mode : {"offline", "live"}) {
    const std::string out = path(std::string("out-") + mode + ".bvh");
    ASSERT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--mode", mode,
                   path("in.bvh"), "-o", out}),
              0);
    const Motion in = io::read_bvh(path("in.bvh")), o = io::read_bvh(out);
    EXPECT_EQ(io::format_bvh(o).substr(0, io::format_bvh(o).find("MOTION")),
              io::format_bvh(in).substr(0, io::format_bvh(in).find("MOTION")));
    ASSERT_EQ(o.frame_count(), in.frame_count());
    EXPECT_EQ(o.frame_time_s, in.frame_time_s);
    EXPECT_LT((o.values.leftCols(12) - in.values.leftCols(12)).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_GT((o.values - in.values).cwiseAbs().maxCoeff(), 1.0) << mode;
  }
  EXPECT_EQ(cli({"inspect", path("lib.rslib")}), 0);
}

TEST_F(Cli, BadInputsFailWithoutLeavingOutput) {
  std::ofstream(path("bad.bvh")) << "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n";
  std::ofstream(path("bad.rslib")) << "not a library";
  const std::string out = path("never.bvh");
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", path("bad.bvh"), "-o",
                 out}),
            1);
  EXPECT_EQ(
      cli({"apply", "--model", path("bad.rslib"), "--style", "elderly", path("b1.bvh"), "-o", out}),
      1);
  EXPECT_EQ(
      cli({"apply", "--model", path("lib.rslib"), "--style", "zombie", path("b1.bvh"), "-o", out}),
      1);
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", path("b1.bvh"), "-o",
                 path("no/such/folder/out.bvh")}),
            1);
  EXPECT_FALSE(std::filesystem::exists(out));
  // Nothing half-written stays in the folder either.
  for (const auto& e : std::filesystem::directory_iterator(dir_))
    EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << e.path();
}

// Bad usage exits 2 (README), whichever part finds it: CLI11 (a missing
// option, an unknown one, a value of the wrong kind or out of its set) or
// the check of the mode's options; --help exits 0.
TEST_F(Cli, BadUsageExitsTwo) {
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib")}), 2);  // the input and -o missing
  EXPECT_EQ(cli({"train", "--no-such-option"}), 2);            // its required options missing first
  EXPECT_EQ(cli({"synth", "-o", path("x.bvh"), "--no-such-option"}), 2);
  EXPECT_EQ(cli({"synth", "--duration", "ten", "-o", path("x.bvh")}), 2);
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--mode", "sideways",
                 path("b1.bvh"), "-o", path("x.bvh")}),
            2);
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--mode", "live",
                 "--method", "interpolate", path("b1.bvh"), "-o", path("x.bvh")}),
            2);
  EXPECT_EQ(cli({}), 2);  // no subcommand
  // A live filter cutoff the filter cannot run with (it fell back to the
  // default without a word).
  for (const char* hz : {"0", "-1", "nan"})
    EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--mode", "live",
                   "--offset-cutoff", hz, path("b1.bvh"), "-o", path("x.bvh")}),
              2)
        << hz;
  // ... and what the options rule out, found after CLI11 is done.
  EXPECT_EQ(cli({"synth", "--style", "normal"}), 2);       // neither -o nor --dataset
  EXPECT_EQ(cli({"eval", "--input", path("b1.bvh")}), 2);  // --input without the other three
  EXPECT_EQ(cli({"eval"}), 2);                             // neither --data nor --input
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly:0.5+elderly:0.5",
                 "--mode", "live", path("b1.bvh"), "-o", path("x.bvh")}),
            2);  // a mix, live
  // A weight is the whole text after its colon ("0.5,active:0.5" was read as 0.5).
  for (const char* style : {"elderly:0.5,active:0.5", "elderly:0.5x", "elderly:", "elderly:nan"})
    EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", style, path("b1.bvh"), "-o",
                   path("x.bvh")}),
              2)
        << style;
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("--no-such-option"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(path("x.bvh")));
  testing::internal::CaptureStdout();
  EXPECT_EQ(cli({"--help"}), 0);
  EXPECT_EQ(cli({"apply", "--help"}), 0);
  EXPECT_NE(testing::internal::GetCapturedStdout().find("--model"), std::string::npos);
}

// An option that only the other mode reads is an error, not ignored (apply and eval).
TEST_F(Cli, AnOptionOfTheOtherModeIsRefused) {
  const std::string out = path("never.bvh");
  const auto apply = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {
        "apply", "--model", path("lib.rslib"), "--style", "elderly", path("b1.bvh"), "-o", out};
    args.insert(args.end(), extra.begin(), extra.end());
    testing::internal::CaptureStderr();
    const int rc = cli(args);
    return std::make_pair(rc, testing::internal::GetCapturedStderr());
  };
  auto [rc, err] = apply({"--mode", "live", "--method", "interpolate"});
  EXPECT_EQ(rc, 2);
  EXPECT_NE(err.find("--method interpolate is offline only"), std::string::npos) << err;
  std::tie(rc, err) = apply({"--match-hz", "10"});
  EXPECT_EQ(rc, 2);
  EXPECT_NE(err.find("--match-hz applies to --mode live only"), std::string::npos) << err;
  std::tie(rc, err) = apply({"--mode", "offline", "--offset-cutoff", "2"});
  EXPECT_EQ(rc, 2);
  EXPECT_NE(err.find("--offset-cutoff"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(out));
  // eval reads the same options the same way.
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli({"eval", "--data", dir_, "--mode", "live", "--method", "interpolate"}), 2);
  err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("--method interpolate is offline only"), std::string::npos) << err;
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli({"eval", "--data", dir_, "--offset-cutoff", "2"}), 2);
  err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("--offset-cutoff applies to --mode live only"), std::string::npos) << err;
  // The same options with their own mode run.
  EXPECT_EQ(apply({"--mode", "live", "--match-hz", "10", "--method", "gamma"}).first, 0);
  EXPECT_EQ(apply({"--method", "interpolate"}).first, 0);
}

}  // namespace
}  // namespace restyle::tools
