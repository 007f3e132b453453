// SPDX-License-Identifier: MIT
#include "support/test_support.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <stdexcept>

namespace restyle::test {

std::string shared_data(const std::string& relative) {
  const char* env = std::getenv("RESTYLE_SHARED_DIR");
  std::string root = env ? env : RESTYLE_SHARED_DIR;
  std::string path = root + "/data/" + relative;
  struct stat st;
  return stat(path.c_str(), &st) == 0 ? path : std::string();
}

std::string temp_dir(const std::string& tag) {
  std::string templ = "/tmp/restyle-" + tag + "-XXXXXX";
  if (!mkdtemp(templ.data())) throw std::runtime_error("mkdtemp failed");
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

}  // namespace restyle::test
