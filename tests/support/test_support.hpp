// SPDX-License-Identifier: MIT
#pragma once

#include <pthread.h>
#include <signal.h>
#include <sys/resource.h>

#include <atomic>
#include <string>
#include <thread>

namespace restyle::test {

// Absolute path of a file under ../shared/data, or "" when the folder is absent
// (the caller then skips with GTEST_SKIP and says why).
std::string shared_data(const std::string& relative);

// A fresh temporary folder for one test under /tmp. Removed with what it
// holds when the test program exits, unless a test failed or
// RESTYLE_KEEP_TEST_DIRS is set: then kept, and its path printed on stderr.
std::string temp_dir(const std::string& tag);

// While it lives, SIGUSR2 reaches the thread that made it every 20 us, with
// a handler installed without SA_RESTART: every blocking or interruptible
// call on that thread sees EINTR as often as it can. The handler before is
// put back at the end. `installed()` is false if sigaction failed.
class SignalStorm {
 public:
  SignalStorm();
  ~SignalStorm();
  SignalStorm(const SignalStorm&) = delete;
  SignalStorm& operator=(const SignalStorm&) = delete;
  bool installed() const { return installed_; }

 private:
  struct sigaction before_ {};
  bool installed_ = false;
  std::atomic<bool> done_{false};
  std::thread storm_;
};

// A file size limit standing in for a full disk: while one is set, writes
// past it fail with EFBIG the way they fail with ENOSPC. SIGXFSZ, which
// would kill the process instead, is ignored while this lives; the limit and
// the handler before are put back at the end. For tests that run alone in
// their process (ctest runs each so).
class FileSizeLimit {
 public:
  FileSizeLimit();
  ~FileSizeLimit();
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;
  // True when the limit was set (or lifted).
  bool set(rlim_t bytes);
  bool lift();

 private:
  struct rlimit before_ {};
  void (*handler_)(int) = SIG_DFL;
};

}  // namespace restyle::test

#define RESTYLE_REQUIRE_DATA(var, rel)                       \
  const std::string var = ::restyle::test::shared_data(rel); \
  if (var.empty())                                           \
  GTEST_SKIP() << "../shared/data/" << (rel)                 \
               << " is absent; "                             \
                  "real-data test skipped"
