// SPDX-License-Identifier: MIT
#include "support/test_support.hpp"

#include <sys/stat.h>
#include <unistd.h>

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

}  // namespace restyle::test
