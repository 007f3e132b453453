// SPDX-License-Identifier: MIT
// The restyle CLI end to end on synthetic clips: train, apply, inspect, and
// bad files that must give one error and leave no output behind.
#include "restyle/tools/cli.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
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
  // An action the library lacks is named with those it has, in both modes.
  for (const char* mode : {"offline", "live"}) {
    testing::internal::CaptureStderr();
    EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--action", "run",
                   "--mode", mode, path("b1.bvh"), "-o", out}),
              1);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_NE(err.find("has no action 'run' (it has: walk)"), std::string::npos) << err;
  }
  EXPECT_FALSE(std::filesystem::exists(out));
  // Nothing half-written stays in the folder either.
  for (const auto& e : std::filesystem::directory_iterator(dir_))
    EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << e.path();
}

// -o naming the input take or the library is refused before anything is
// written: both files stay as they were, byte for byte.
TEST_F(Cli, ApplyRefusesToWriteOverItsInputOrTheLibrary) {
  const auto bytes = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  const std::string take = bytes(path("b1.bvh")), lib = bytes(path("lib.rslib"));
  ASSERT_FALSE(take.empty());
  ASSERT_FALSE(lib.empty());
  for (const char* mode : {"offline", "live"}) {
    testing::internal::CaptureStderr();
    EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--mode", mode,
                   path("b1.bvh"), "-o", path("b1.bvh")}),
              2);
    // The same file by another name.
    EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--mode", mode,
                   path("b1.bvh"), "-o", dir_ + "/./lib.rslib"}),
              2);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_NE(err.find("is the input take"), std::string::npos) << err;
    EXPECT_NE(err.find("is the style library"), std::string::npos) << err;
  }
  EXPECT_EQ(bytes(path("b1.bvh")), take);
  EXPECT_EQ(bytes(path("lib.rslib")), lib);
  // A pipe is not written over either (it would have become a file).
  ASSERT_EQ(::mkfifo(path("pipe.bvh").c_str(), 0600), 0);
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", path("b1.bvh"), "-o",
                 path("pipe.bvh")}),
            1);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find(path("pipe.bvh") + ": is a pipe"), std::string::npos) << err;
  EXPECT_TRUE(std::filesystem::is_fifo(path("pipe.bvh")));
  // Another existing file is written over, as before.
  std::ofstream(path("old.bvh")) << "stale";
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", path("b1.bvh"), "-o",
                 path("old.bvh")}),
            0);
  EXPECT_EQ(io::read_bvh(path("old.bvh")).frame_count(),
            io::read_bvh(path("b1.bvh")).frame_count());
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
  EXPECT_EQ(cli({"synth", "--style", "normal"}), 2);             // neither -o nor --dataset
  EXPECT_EQ(cli({"eval", "--input", path("b1.bvh")}), 2);        // --input without the other three
  EXPECT_EQ(cli({"eval", "--truth-other", path("b1.bvh")}), 2);  // one clip's option alone
  // One clip with the protocol's options, which it would ignore.
  for (const auto& [extra, value] :
       std::vector<std::pair<std::string, std::string>>{{"--data", dir_},
                                                        {"--out-dir", dir_},
                                                        {"--method", "interpolate"},
                                                        {"--styles", "elderly"},
                                                        {"--offset-cutoff", "3"},
                                                        {"--mode", "live"}})
    EXPECT_EQ(cli({"eval", "--base-ref", path("b1.bvh"), "--input", path("b2.bvh"), "--output",
                   path("b2.bvh"), "--truth", path("t1.bvh"), extra, value}),
              2)
        << extra;
  EXPECT_EQ(cli({"eval"}), 2);  // neither --data nor --input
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

// eval's take lists are numbers or a usage error naming the option (an
// empty list crashed, a letter said "stoi"); a protocol that finds no clip
// is an error, not an empty table and exit 0.
TEST_F(Cli, EvalRefusesBadTakeListsAndAProtocolWithNoClip) {
  const std::string data = path("data");
  ASSERT_EQ(cli({"synth", "--dataset", data, "--takes", "2"}), 0);
  for (const auto& [option, list] :
       std::vector<std::pair<std::string, std::string>>{{"--train-takes", ""},
                                                        {"--train-takes", "a,b"},
                                                        {"--train-takes", "1,,3"},
                                                        {"--train-takes", "1,"},
                                                        {"--test-takes", "0"},
                                                        {"--test-takes", "-2"},
                                                        {"--test-takes", "1000"}}) {
    testing::internal::CaptureStderr();
    EXPECT_EQ(
        cli({"eval", "--data", data, "--styles", "elderly", "--actions", "walk", option, list}), 2)
        << option << " '" << list << "'";
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_NE(err.find(option + " '" + list + "' is not a list of take numbers"), std::string::npos)
        << err;
  }
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli({"eval", "--data", data, "--actions", "wlak"}), 1);
  EXPECT_EQ(cli({"eval", "--data", dir_}), 1);  // clips, none named as --pattern says
  std::string err = testing::internal::GetCapturedStderr();
  testing::internal::GetCapturedStdout();
  EXPECT_NE(err.find("no clip in " + data + " matches --pattern"), std::string::npos) << err;
  EXPECT_NE(err.find("for --actions wlak"), std::string::npos) << err;
  EXPECT_NE(err.find("no clip in " + dir_ + " matches --pattern"), std::string::npos) << err;
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli({"eval", "--data", data, "--actions", ","}), 2);
  err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("--actions ',' names no action"), std::string::npos) << err;
  // The same data set with good lists runs and scores (takes 1 and 2 only).
  testing::internal::CaptureStdout();
  EXPECT_EQ(
      cli({"eval", "--data", data, "--styles", "elderly", "--actions", "walk", "--train-takes", "1",
           "--test-takes", "2", "--other-take", "1", "--ref-take", "1"}),
      0);
  const std::string table = testing::internal::GetCapturedStdout();
  EXPECT_NE(table.find("walk    elderly      002"), std::string::npos) << table;
}

// What a command prints on stdout and its exit status.
std::pair<int, std::string> shell(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, out};
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

// "key value" lines of a report, in order.
std::vector<std::pair<std::string, std::string>> report_lines(const std::string& text) {
  std::vector<std::pair<std::string, std::string>> lines;
  std::istringstream in(text);
  std::string key, value;
  while (in >> key >> value) lines.emplace_back(key, value);
  return lines;
}

// One clip's report is stylescore.py's, key for key and value for value, and
// an error names the file as stylescore.py does.
TEST_F(Cli, OneClipEvalPrintsWhatStylescorePyPrints) {
  RESTYLE_REQUIRE_DATA(data, "bandai-2");
  const std::string scorer = data.substr(0, data.rfind("/data/")) + "/eval/stylescore.py";
  if (std::system("/usr/bin/python3 -c 'import numpy, scipy.signal' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 lacks numpy or scipy; skipped";
  ASSERT_EQ(cli({"synth", "--style", "elderly", "--phase", "0.6", "--heading", "90", "-o",
                 path("t2.bvh")}),
            0);
  ASSERT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", path("b2.bvh"), "-o",
                 path("out.bvh")}),
            0);
  const std::vector<std::string> args = {
      "--base-ref",    path("b1.bvh"), "--input",      path("b2.bvh"),  "--output",
      path("out.bvh"), "--truth",      path("t1.bvh"), "--truth-other", path("t2.bvh")};
  std::string py = "/usr/bin/python3 " + scorer;
  for (const std::string& a : args) py += " '" + a + "'";
  for (const bool json : {false, true}) {
    std::vector<std::string> ours = {"eval"};
    ours.insert(ours.end(), args.begin(), args.end());
    if (json) ours.push_back("--json");
    ::testing::internal::CaptureStdout();
    const int rc = cli(ours);
    const std::string text = ::testing::internal::GetCapturedStdout();
    ASSERT_EQ(rc, 0);
    const auto [py_rc, py_text] = shell(py + (json ? " --json" : ""));
    ASSERT_EQ(py_rc, 0) << py_text;
    if (json) {
      // One object each; the same keys in the same order, numbers within 1e-6.
      std::string a = text, b = py_text;
      for (std::string* t : {&a, &b})
        for (char& ch : *t)
          if (ch == '{' || ch == '}' || ch == ',' || ch == ':' || ch == '"') ch = ' ';
      const auto la = report_lines(a), lb = report_lines(b);
      ASSERT_EQ(la.size(), lb.size()) << text << py_text;
      for (size_t i = 0; i < la.size(); ++i) {
        EXPECT_EQ(la[i].first, lb[i].first);
        if (la[i].second == "null" || lb[i].second == "null") {
          EXPECT_EQ(la[i].second, lb[i].second) << la[i].first;  // an undefined gap_closed
          continue;
        }
        EXPECT_NEAR(std::stod(la[i].second), std::stod(lb[i].second),
                    1e-6 * std::max(1.0, std::fabs(std::stod(lb[i].second))))
            << la[i].first;
      }
      continue;
    }
    const auto la = report_lines(text), lb = report_lines(py_text);
    ASSERT_EQ(la.size(), lb.size()) << text << "--- stylescore.py:\n" << py_text;
    EXPECT_GE(la.size(), 17u);  // cycles, jerks, frames and the root's translation among them
    for (size_t i = 0; i < la.size(); ++i) {
      EXPECT_EQ(la[i].first, lb[i].first);
      if (la[i].second == "None" || lb[i].second == "None") {
        EXPECT_EQ(la[i].second, lb[i].second) << la[i].first;  // an undefined gap_closed
        continue;
      }
      // Four decimals each: a last digit may round the other way.
      EXPECT_NEAR(std::stod(la[i].second), std::stod(lb[i].second), 1.01e-4) << la[i].first;
    }
  }
  // A clip without a gait cycle: the same words, naming the file.
  {
    Motion still = io::read_bvh(path("t1.bvh"));
    for (Eigen::Index t = 1; t < still.values.rows(); ++t)
      still.values.row(t) = still.values.row(0);
    io::write_bvh(path("still.bvh"), still);
  }
  std::vector<std::string> bad = {"eval"};
  bad.insert(bad.end(), args.begin(), args.end());
  bad[8] = path("still.bvh");  // the truth
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(cli(bad), 1);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find(path("still.bvh") + ": no complete gait cycle found"), std::string::npos)
      << err;
  std::string py_bad = "/usr/bin/python3 " + scorer;
  for (size_t i = 1; i < bad.size(); ++i) py_bad += " '" + bad[i] + "'";
  const auto [bad_rc, bad_text] = shell(py_bad + " 2>&1");
  EXPECT_NE(bad_rc, 0);
  EXPECT_NE(bad_text.find(path("still.bvh") + ": no complete gait cycle found"), std::string::npos)
      << bad_text;
  EXPECT_EQ(cli({"eval", "--data", dir_, "--json"}), 2);  // --json reports one clip
}

// A run given to a library of walks was restyled as a walk without a word
// (the nearest action is taken, however far). apply now says how far the
// clip's cycle is from the action's base cycle, and warns when it is far.
TEST_F(Cli, ApplyWarnsWhenTheClipIsFarFromTheActionsBaseCycle) {
  RESTYLE_REQUIRE_DATA(data, "bandai-2");
  const auto take = [&](const std::string& name) { return data + "/dataset-2_" + name + ".bvh"; };
  ASSERT_EQ(cli({"train", "--action", "walk", "--from", "normal", "--to", "elderly", "--base",
                 take("walk_normal_001"), take("walk_normal_003"), "--target",
                 take("walk_elderly_001"), take("walk_elderly_003"), "-o", path("walk.rslib")}),
            0);
  for (const char* mode : {"offline", "live"})
    for (const bool run : {true, false}) {
      const std::string in = take(run ? "run_normal_002" : "walk_normal_002");
      ::testing::internal::CaptureStdout();
      ::testing::internal::CaptureStderr();
      const int rc = cli({"apply", "--model", path("walk.rslib"), "--style", "elderly", "--mode",
                          mode, in, "-o", path("o.bvh")});
      const std::string out = ::testing::internal::GetCapturedStdout();
      const std::string err = ::testing::internal::GetCapturedStderr();
      EXPECT_EQ(rc, 0) << err;
      EXPECT_NE(out.find("deg from walk's normal cycle"), std::string::npos) << mode << out;
      if (run) {
        EXPECT_NE(err.find(in + ": warning: its cycle is"), std::string::npos) << mode << err;
        // --action could not help: the library has walk alone.
        EXPECT_NE(err.find("it may be another action, or not normal (the library has no other "
                           "action)"),
                  std::string::npos)
            << err;
      } else {
        EXPECT_EQ(err, "") << mode;
      }
    }
}

// A clip that cannot be trained on is named by its file ("target clip 1"
// left the user to count), and extending a library with another K or N
// than its action has is refused rather than ignored.
TEST_F(Cli, TrainNamesTheClipItCannotUseAndKeepsAnActionsShape) {
  ASSERT_EQ(cli({"synth", "--style", "elderly", "--duration", "0.6", "-o", path("short.bvh")}), 0);
  const auto train = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {"train", "--to", "elderly", "--base", path("b1.bvh")};
    args.insert(args.end(), extra.begin(), extra.end());
    testing::internal::CaptureStdout();
    testing::internal::CaptureStderr();
    const int rc = cli(args);
    testing::internal::GetCapturedStdout();
    return std::make_pair(rc, testing::internal::GetCapturedStderr());
  };
  auto [rc, err] = train({"--target", path("t1.bvh"), path("short.bvh"), "-o", path("new.rslib")});
  EXPECT_EQ(rc, 1);
  EXPECT_NE(err.find("target clip " + path("short.bvh") + " holds no complete cycle"),
            std::string::npos)
      << err;
  std::tie(rc, err) =
      train({path("short.bvh"), "--target", path("t1.bvh"), "-o", path("new.rslib")});
  EXPECT_EQ(rc, 1);
  EXPECT_NE(err.find("base clip " + path("short.bvh")), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(path("new.rslib")));
  // lib.rslib's walk has K = 2, N = 32 (the defaults it was trained with).
  std::tie(rc, err) = train({"--target", path("t1.bvh"), "-o", path("lib.rslib"), "--steps", "1"});
  EXPECT_EQ(rc, 2);
  EXPECT_NE(err.find("--steps 1: the library's action 'walk' has 2 steps a cycle"),
            std::string::npos)
      << err;
  std::tie(rc, err) =
      train({"--target", path("t1.bvh"), "-o", path("lib.rslib"), "--samples", "16"});
  EXPECT_EQ(rc, 2);
  EXPECT_NE(err.find("--samples 16: the library's action 'walk' has 32 samples a step"),
            std::string::npos)
      << err;
  // The values it has, given or not, extend it.
  EXPECT_EQ(train({"--target", path("t1.bvh"), "-o", path("lib.rslib"), "--steps", "2", "--samples",
                   "32"})
                .first,
            0);
}

// Numbers no run can use are usage errors naming the option, found before
// any file is read: a NaN weight was blamed on the output file (offline) or
// on the style (live), a negative cutoff on the library written.
TEST_F(Cli, NumbersOutOfTheirRangeAreUsageErrors) {
  const std::string out = path("never.bvh"), lib = path("never.rslib");
  const auto run = [&](std::vector<std::string> args, const std::string& expect) {
    testing::internal::CaptureStderr();
    EXPECT_EQ(cli(args), 2) << args[1] << " ... " << args.back();
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_NE(err.find(expect), std::string::npos) << err;
  };
  for (const char* w : {"nan", "inf", "-inf", "1e39"})
    for (const char* mode : {"offline", "live"})
      run({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--mode", mode,
           path("b1.bvh"), "-o", out, "--weight", w},
          "--weight");
  const std::vector<std::string> train = {
      "train", "--to", "elderly", "--base", path("b1.bvh"), "--target", path("t1.bvh"), "-o", lib};
  for (const char* c : {"-3", "nan"}) {
    std::vector<std::string> args = train;
    args.insert(args.end(), {"--cutoff", c});
    run(args, "--cutoff");
    args = train;
    args.insert(args.end(), {"--cutoff-hz", c});
    run(args, "--cutoff-hz");
  }
  run({"eval", "--data", dir_, "--cutoff", "-1"}, "--cutoff");
  // A mix ending in '+', and --weight beside a mix whose every style has
  // a weight of its own (it was dropped without a word).
  run({"apply", "--model", path("lib.rslib"), "--style", "elderly:0.5+", path("b1.bvh"), "-o", out},
      "empty style name");
  run({"apply", "--model", path("lib.rslib"), "--style", "elderly:0.5", "--weight", "0.2",
       path("b1.bvh"), "-o", out},
      "--weight applies to no style");
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(lib));
  // What the options allow still runs: a negative weight, --weight for the
  // style of a mix without one (the same output as giving it there), and a
  // cutoff of 0 (no low-pass).
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly", "--weight", "-0.5",
                 path("b1.bvh"), "-o", path("neg.bvh")}),
            0);
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly:0.25+elderly",
                 "--weight", "0.5", path("b1.bvh"), "-o", path("mix.bvh")}),
            0);
  EXPECT_EQ(cli({"apply", "--model", path("lib.rslib"), "--style", "elderly:0.25+elderly:0.5",
                 path("b1.bvh"), "-o", path("mix2.bvh")}),
            0);
  EXPECT_EQ(io::format_bvh(io::read_bvh(path("mix.bvh"))),
            io::format_bvh(io::read_bvh(path("mix2.bvh"))));
  std::vector<std::string> args = train;
  args.insert(args.end(), {"--cutoff", "0"});
  EXPECT_EQ(cli(args), 0);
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
