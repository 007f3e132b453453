// SPDX-License-Identifier: MIT
// When restyled runs itself again with its heap on transparent huge pages
// (daemon/include/restyle/daemon/heap_pages.hpp). The run itself is checked on
// the real executable in integration_test.cpp (RunsWithItsHeapOnHugePages).
#include "restyle/daemon/heap_pages.hpp"

#include <gtest/gtest.h>

#include <string>

namespace restyle::daemon {
namespace {

TEST(HeapPages, AnUntouchedEnvironmentRunsAgain) {
  EXPECT_EQ(heap_pages_decision(nullptr, nullptr, nullptr), HeapPages::kReexec);
  EXPECT_EQ(heap_pages_decision("", "", ""), HeapPages::kReexec);
  // Other tunables, and names that only start like it, leave the choice open.
  EXPECT_EQ(heap_pages_decision("glibc.malloc.arena_max=2", nullptr, nullptr), HeapPages::kReexec);
  EXPECT_EQ(
      heap_pages_decision("glibc.malloc.hugetlbx=0:x.glibc.malloc.hugetlb=0", nullptr, nullptr),
      HeapPages::kReexec);
  // Only "0" opts out; a preload that is not valgrind's changes nothing.
  EXPECT_EQ(heap_pages_decision(nullptr, "1", "/usr/lib/libheaptrack_preload.so"),
            HeapPages::kReexec);
}

TEST(HeapPages, WhatItAddsIsSeenOnTheSecondRun) {
  // The second run must not run again: what with_hugetlb() wrote is taken
  // for "on", whatever else the user's GLIBC_TUNABLES held.
  for (const char* before : {"", "glibc.malloc.arena_max=2", "a=1:b=2", "glibc.rtld.x=1:"}) {
    const std::string after = with_hugetlb(before);
    EXPECT_NE(after.find(before), std::string::npos) << "lost the user's tunables: " << after;
    EXPECT_EQ(heap_pages_decision(after.c_str(), nullptr, nullptr), HeapPages::kOn) << after;
  }
  EXPECT_EQ(with_hugetlb(""), "glibc.malloc.hugetlb=1");
}

TEST(HeapPages, TheUsersOwnSettingWins) {
  EXPECT_EQ(heap_pages_decision("glibc.malloc.hugetlb=0", nullptr, nullptr),
            HeapPages::kUserChoice);
  EXPECT_EQ(
      heap_pages_decision("glibc.malloc.arena_max=1:glibc.malloc.hugetlb=2", nullptr, nullptr),
      HeapPages::kUserChoice);
  // Set to 1 by the user counts as on, even with the opt-out also set.
  EXPECT_EQ(heap_pages_decision("glibc.malloc.hugetlb=1", "0", nullptr), HeapPages::kOn);
  EXPECT_EQ(heap_pages_decision(nullptr, "0", nullptr), HeapPages::kOptedOut);
}

TEST(HeapPages, ValgrindKeepsItsClient) {
  EXPECT_EQ(heap_pages_decision(nullptr, nullptr,
                                "/usr/libexec/valgrind/vgpreload_core-amd64-linux.so:"
                                "/usr/libexec/valgrind/vgpreload_memcheck-amd64-linux.so"),
            HeapPages::kValgrind);
}

TEST(HeapPages, EveryStatusHasItsOwnLogLine) {
  const HeapPages all[] = {HeapPages::kOn,        HeapPages::kUserChoice,  HeapPages::kOptedOut,
                           HeapPages::kNoThp,     HeapPages::kUnsupported, HeapPages::kValgrind,
                           HeapPages::kExecFailed};
  for (HeapPages a : all) {
    for (HeapPages b : all) {
      if (a != b) {
        EXPECT_STRNE(describe(a), describe(b));
      }
    }
  }
}

}  // namespace
}  // namespace restyle::daemon
