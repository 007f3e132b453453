// SPDX-License-Identifier: MIT
#include "support/test_support.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace restyle::test {

std::string shared_data(const std::string& relative) {
  const char* env = std::getenv("RESTYLE_SHARED_DIR");
  std::string root = env ? env : RESTYLE_SHARED_DIR;
  std::string path = root + "/data/" + relative;
  struct stat st;
  return stat(path.c_str(), &st) == 0 ? path : std::string();
}

namespace {

// The folders temp_dir made in this process, removed when it exits (never
// destroyed itself: the exit handler reads it).
struct TempDirs {
  std::mutex mutex;
  std::vector<std::string> paths;
  pid_t owner = 0;
};
TempDirs& temp_dirs() {
  static TempDirs* dirs = new TempDirs;
  return *dirs;
}

void remove_temp_dirs() {
  TempDirs& dirs = temp_dirs();
  const std::lock_guard<std::mutex> lock(dirs.mutex);
  if (::getpid() != dirs.owner) return;  // a forked child's exit leaves them to its parent
  const bool keep = std::getenv("RESTYLE_KEEP_TEST_DIRS") != nullptr ||
                    ::testing::UnitTest::GetInstance()->Failed();
  for (const std::string& path : dirs.paths) {
    if (keep) {
      std::fprintf(stderr, "test folder kept: %s\n", path.c_str());
    } else {
      std::error_code ec;  // a file a child still writes is not worth a failed exit
      std::filesystem::remove_all(path, ec);
      if (ec)
        std::fprintf(stderr, "test folder %s not removed: %s\n", path.c_str(),
                     ec.message().c_str());
    }
  }
  dirs.paths.clear();
}

}  // namespace

std::string temp_dir(const std::string& tag) {
  std::string templ = "/tmp/restyle-" + tag + "-XXXXXX";
  if (!mkdtemp(templ.data())) throw std::runtime_error("mkdtemp failed");
  TempDirs& dirs = temp_dirs();
  const std::lock_guard<std::mutex> lock(dirs.mutex);
  if (dirs.owner != ::getpid()) {  // the first folder of this process
    dirs.owner = ::getpid();
    dirs.paths.clear();
    std::atexit(remove_temp_dirs);
  }
  dirs.paths.push_back(templ);
  return templ;
}

namespace {
void ignore_signal(int) {}
}  // namespace

SignalStorm::SignalStorm() {
  struct sigaction quiet {};
  quiet.sa_handler = ignore_signal;
  sigemptyset(&quiet.sa_mask);
  quiet.sa_flags = 0;  // no SA_RESTART
  installed_ = sigaction(SIGUSR2, &quiet, &before_) == 0;
  if (!installed_) return;
  const pthread_t target = pthread_self();
  storm_ = std::thread([this, target] {
    while (!done_.load()) {
      pthread_kill(target, SIGUSR2);
      std::this_thread::sleep_for(std::chrono::microseconds(20));
    }
  });
}

SignalStorm::~SignalStorm() {
  done_ = true;
  if (storm_.joinable()) storm_.join();
  if (installed_) sigaction(SIGUSR2, &before_, nullptr);
}

FileSizeLimit::FileSizeLimit() {
  if (getrlimit(RLIMIT_FSIZE, &before_) != 0) before_.rlim_cur = before_.rlim_max = RLIM_INFINITY;
  handler_ = std::signal(SIGXFSZ, SIG_IGN);
}

FileSizeLimit::~FileSizeLimit() {
  lift();
  std::signal(SIGXFSZ, handler_);
}

bool FileSizeLimit::set(rlim_t bytes) {
  struct rlimit small = before_;
  small.rlim_cur = bytes;
  return setrlimit(RLIMIT_FSIZE, &small) == 0;
}

bool FileSizeLimit::lift() { return setrlimit(RLIMIT_FSIZE, &before_) == 0; }

}  // namespace restyle::test
