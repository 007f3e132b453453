// SPDX-License-Identifier: MIT
// io::MappedFile when the file is truncated under its mapping: the bytes that
// went away read as zeros and say where, instead of a SIGBUS that ends the
// process; a SIGBUS that is not about its bytes still ends it.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "restyle/io/errors.hpp"
#include "support/test_support.hpp"

namespace restyle::io {
namespace {

const std::size_t kPage = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));

// A file of `size` bytes, byte i holding (i % 251) + 1 (never 0).
std::string patterned(const std::string& dir, const std::string& name, std::size_t size) {
  std::string bytes(size, '\0');
  for (std::size_t i = 0; i < size; ++i) bytes[i] = static_cast<char>(i % 251 + 1);
  const std::string path = dir + "/" + name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

void truncate_to(const std::string& path, std::size_t size) {
  ASSERT_EQ(::truncate(path.c_str(), static_cast<off_t>(size)), 0) << path;
}

// Every byte read, the way a parser would go through them.
std::vector<unsigned char> read_all(std::string_view bytes) { return {bytes.begin(), bytes.end()}; }

TEST(MappedFile, BytesTruncatedUnderItReadAsZerosAndSayWhere) {
  const std::string dir = test::temp_dir("mapped-truncated");
  const std::string path = patterned(dir, "take.rsrec", 5 * kPage);
  MappedFile file(path);
  ASSERT_EQ(file.bytes().size(), 5 * kPage);
  EXPECT_EQ(file.lost_from(), std::string_view::npos);
  EXPECT_TRUE(file.readable(file.bytes()));

  // Half of page 2 stays in the file: that page still reads (the kernel
  // gives zeros past the end in it); pages 3 and 4 are gone.
  truncate_to(path, 2 * kPage + kPage / 2);
  const std::vector<unsigned char> seen = read_all(file.bytes());
  for (std::size_t i = 0; i < 2 * kPage + kPage / 2; ++i)
    ASSERT_EQ(seen[i], i % 251 + 1) << "byte " << i << " was in the file";
  for (std::size_t i = 2 * kPage + kPage / 2; i < seen.size(); ++i)
    ASSERT_EQ(seen[i], 0) << "byte " << i << " went away";
  // Page 3 faulted; page 2, which ends in zeros without a fault, is not
  // trusted either.
  EXPECT_EQ(file.lost_from(), 2 * kPage);

  EXPECT_TRUE(file.readable(file.bytes().substr(0, 2 * kPage)));
  EXPECT_FALSE(file.readable(file.bytes().substr(2 * kPage - 10, 20)));
  EXPECT_FALSE(file.readable(file.bytes().substr(2 * kPage + 10, 20)));
  EXPECT_FALSE(file.readable(file.bytes().substr(4 * kPage, 5)));
  const std::string other = "not in the file";
  EXPECT_TRUE(file.readable(other));
  const FileError e = file.lost_error();
  EXPECT_EQ(e.path(), path);
  EXPECT_NE(e.reason().find("changed while it was read: from byte " + std::to_string(2 * kPage)),
            std::string::npos)
      << e.what();
}

TEST(MappedFile, AFileNotYetReadIsCaughtAtTheFirstPageItLost) {
  // readable() asks for the pages itself, so a reader that checks before it
  // reads never sees the zeros.
  const std::string dir = test::temp_dir("mapped-unread");
  const std::string path = patterned(dir, "take.rsrec", 8 * kPage);
  MappedFile file(path);
  truncate_to(path, 0);
  EXPECT_FALSE(file.readable(file.bytes().substr(6 * kPage, 100)));
  EXPECT_EQ(file.lost_from(), 5 * kPage);
  // An earlier page faults later: the first byte lost is the lowest.
  EXPECT_FALSE(file.readable(file.bytes().substr(kPage, 1)));
  EXPECT_EQ(file.lost_from(), 0u);
}

TEST(MappedFile, ACutInsideTheLastPageIsFoundByTheFilesSize) {
  // No page after the last one to fault: a cut there leaves zeros at the
  // end of a page that still reads, and only the size tells.
  const std::string dir = test::temp_dir("mapped-last-page");
  const std::string path = patterned(dir, "take.rsrec", 3 * kPage + 100);
  MappedFile file(path);
  truncate_to(path, 3 * kPage + 50);
  EXPECT_TRUE(file.readable(file.bytes().substr(3 * kPage, 40)));
  EXPECT_TRUE(file.readable(file.bytes().substr(0, kPage)));
  EXPECT_FALSE(file.readable(file.bytes().substr(3 * kPage + 40, 20)));
  EXPECT_EQ(file.lost_from(), 3 * kPage);
}

TEST(MappedFile, EachFileKnowsOnlyItsOwnLoss) {
  const std::string dir = test::temp_dir("mapped-two");
  const std::string a = patterned(dir, "a.rsrec", 4 * kPage);
  const std::string b = patterned(dir, "b.rsrec", 4 * kPage);
  MappedFile fa(a);
  MappedFile fb(b);
  truncate_to(a, kPage);
  (void)read_all(fa.bytes());
  const std::vector<unsigned char> seen = read_all(fb.bytes());
  EXPECT_EQ(fa.lost_from(), 0u);
  EXPECT_EQ(fb.lost_from(), std::string_view::npos);
  for (std::size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], i % 251 + 1) << i;
}

TEST(MappedFile, GuardsAreReusedAndOneTooManyIsReadOntoTheHeap) {
  const std::string dir = test::temp_dir("mapped-many");
  const std::string path = patterned(dir, "take.rsrec", 2 * kPage);
  // Far more files than guards, one after another: each guard comes back.
  for (int i = 0; i < 1000; ++i) {
    MappedFile f(path);
    ASSERT_EQ(f.bytes().size(), 2 * kPage);
  }
  // 256 at once are mapped and guarded; the 257th is a copy, which a
  // truncation does not touch.
  std::vector<std::string> paths;
  std::vector<std::unique_ptr<MappedFile>> open;
  for (int i = 0; i < 257; ++i) {
    paths.push_back(patterned(dir, "t" + std::to_string(i), 2 * kPage));
    open.push_back(std::make_unique<MappedFile>(paths.back()));
  }
  for (const std::string& p : paths) truncate_to(p, 0);
  for (int i = 0; i < 257; ++i) {
    const std::vector<unsigned char> seen = read_all(open[static_cast<std::size_t>(i)]->bytes());
    if (i < 256) {
      EXPECT_EQ(open[static_cast<std::size_t>(i)]->lost_from(), 0u) << "file " << i;
      EXPECT_EQ(seen[10], 0) << "file " << i;
    } else {
      EXPECT_EQ(open[static_cast<std::size_t>(i)]->lost_from(), std::string_view::npos);
      EXPECT_EQ(seen[10], 11) << "the copy keeps what it read";
    }
  }
}

// The folder for a death test. Its "threadsafe" child runs the test again
// from the start in a new process, and dies there: it takes the folder its
// parent made (named in the environment it inherits) rather than making one
// that nothing would remove.
std::string death_test_dir(const std::string& tag) {
  const std::string name = "RESTYLE_DEATH_TEST_DIR_" + tag;
  if (const char* made = std::getenv(name.c_str())) return made;
  const std::string dir = test::temp_dir(tag);
  ::setenv(name.c_str(), dir.c_str(), 1);
  return dir;
}

// How a SIGBUS that is not about a MappedFile's bytes ends the process: by
// the signal; under AddressSanitizer, whose handler was there before the
// guard, by its report of the SIGBUS (and its abort).
#if defined(__SANITIZE_ADDRESS__)
constexpr const char* kSigbusReport = "AddressSanitizer: BUS";
bool ended_by_sigbus(int status) {
  return WIFSIGNALED(status) || (WIFEXITED(status) && WEXITSTATUS(status) != 0);
}
#else
constexpr const char* kSigbusReport = "";
bool ended_by_sigbus(int status) { return WIFSIGNALED(status) && WTERMSIG(status) == SIGBUS; }
#endif

TEST(MappedFileDeathTest, ASigbusElsewhereStillEndsTheProcess) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const std::string dir = death_test_dir("mapped-elsewhere");
  const std::string guarded = patterned(dir, "guarded.rsrec", 2 * kPage);
  const std::string bare = patterned(dir, "bare.bin", 2 * kPage);
  // A fault in a mapping of someone else's.
  EXPECT_EXIT(
      {
        MappedFile file(guarded);
        const int fd = ::open(bare.c_str(), O_RDONLY);
        void* p = ::mmap(nullptr, 2 * kPage, PROT_READ, MAP_PRIVATE, fd, 0);
        if (p == MAP_FAILED || ::truncate(bare.c_str(), 0) != 0) std::_Exit(3);
        const volatile char c = static_cast<const char*>(p)[kPage];
        (void)c;
        std::_Exit(0);
      },
      ended_by_sigbus, kSigbusReport);
  // A SIGBUS a process sent.
  EXPECT_EXIT(
      {
        MappedFile file(guarded);
        std::raise(SIGBUS);
        std::_Exit(0);
      },
      ended_by_sigbus, kSigbusReport);
}

extern "C" void exit_42(int, siginfo_t*, void*) { std::_Exit(42); }

TEST(MappedFileDeathTest, ASigbusElsewhereGoesToTheHandlerThatWasThereBefore) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");  // a fresh process: no guard yet
  const std::string dir = death_test_dir("mapped-chained");
  const std::string guarded = patterned(dir, "guarded.rsrec", 2 * kPage);
  const std::string bare = patterned(dir, "bare.bin", 2 * kPage);
  EXPECT_EXIT(
      {
        struct sigaction sa {};
        sa.sa_sigaction = exit_42;
        sa.sa_flags = SA_SIGINFO;
        ::sigemptyset(&sa.sa_mask);
        if (::sigaction(SIGBUS, &sa, nullptr) != 0) std::_Exit(3);
        MappedFile file(guarded);
        truncate_to(guarded, 0);
        // Its own fault is the guard's: the process goes on.
        if (file.readable(file.bytes())) std::_Exit(4);
        const int fd = ::open(bare.c_str(), O_RDONLY);
        void* p = ::mmap(nullptr, 2 * kPage, PROT_READ, MAP_PRIVATE, fd, 0);
        if (p == MAP_FAILED || ::truncate(bare.c_str(), 0) != 0) std::_Exit(5);
        const volatile char c = static_cast<const char*>(p)[kPage];
        (void)c;
        std::_Exit(0);
      },
      ::testing::ExitedWithCode(42), "");
}

}  // namespace
}  // namespace restyle::io
