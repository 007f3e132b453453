// SPDX-License-Identifier: MIT
// An output that exists and is not a regular file (a pipe, a device, a
// folder) is refused by every writer before it writes, and stays what it
// was: the rename that ends a write would have put a file in its place.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "restyle/core/synth.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/recording.hpp"
#include "support/test_support.hpp"

namespace restyle::io {
namespace {

namespace fs = std::filesystem;

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

bool is_fifo(const std::string& p) {
  struct stat st {};
  return ::lstat(p.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
}

TEST(OutputFile, APipeIsRefusedByEveryWriterAndStaysAPipe) {
  const std::string dir = test::temp_dir("output-file");
  const std::string fifo = dir + "/take.bvh";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const Motion m = synthesize_gait({});
  const std::string why = fifo + ": is a pipe, not a file an output can be written to";
  EXPECT_NE(error_of([&] { check_output_file(fifo); }).find(why), std::string::npos);
  for (const Existing e : {Existing::kReplace, Existing::kKeep})
    EXPECT_NE(error_of([&] { (void)write_file_atomic(fifo, "x", e); }).find(why),
              std::string::npos);
  EXPECT_NE(error_of([&] { write_bvh(fifo, m); }).find(why), std::string::npos);
  EXPECT_NE(error_of([&] { BvhWriter w(fifo, m.skeleton); }).find(why), std::string::npos);
  EXPECT_NE(error_of([&] { RecordingWriter w(fifo, "alice"); }).find(why), std::string::npos);
  EXPECT_TRUE(is_fifo(fifo));
  // Nothing else was left in the folder (no temporary, no numbered copy).
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) entries += e.path() == fifo ? 0 : 1;
  EXPECT_EQ(entries, 0);
}

TEST(OutputFile, ADeviceAndAFolderAreNamedAsSuch) {
  // Only looked at (lstat), never opened.
  EXPECT_NE(
      error_of([] { check_output_file("/dev/null"); }).find("/dev/null: is a character device"),
      std::string::npos);
  const std::string dir = test::temp_dir("output-file");
  EXPECT_NE(error_of([&] { check_output_file(dir); }).find(dir + ": is a directory"),
            std::string::npos);
}

TEST(OutputFile, AFileALinkAndANewNameAreWritten) {
  const std::string dir = test::temp_dir("output-file");
  std::ofstream(dir + "/old.txt") << "old";
  std::ofstream(dir + "/target.txt") << "target";
  fs::create_symlink(dir + "/target.txt", dir + "/link.txt");
  for (const char* name : {"old.txt", "link.txt", "new.txt"}) {
    EXPECT_EQ(error_of([&] { check_output_file(dir + "/" + name); }), "") << name;
    EXPECT_EQ(write_file_atomic(dir + "/" + name, "new"), dir + "/" + name);
    EXPECT_EQ(read_file(dir + "/" + name), "new") << name;
  }
  // The link was replaced by the file; what it pointed to is untouched.
  EXPECT_FALSE(fs::is_symlink(dir + "/link.txt"));
  EXPECT_EQ(read_file(dir + "/target.txt"), "target");
}

}  // namespace
}  // namespace restyle::io
