// SPDX-License-Identifier: MIT
#pragma once

#include <string>

namespace restyle::test {

// Absolute path of a file under ../shared/data, or "" when the folder is absent
// (the caller then skips with GTEST_SKIP and says why).
std::string shared_data(const std::string& relative);

// A fresh temporary folder for one test, removed by the OS's tmp cleaning.
std::string temp_dir(const std::string& tag);

}  // namespace restyle::test

#define RESTYLE_REQUIRE_DATA(var, rel)                       \
  const std::string var = ::restyle::test::shared_data(rel); \
  if (var.empty())                                           \
  GTEST_SKIP() << "../shared/data/" << (rel)                 \
               << " is absent; "                             \
                  "real-data test skipped"
