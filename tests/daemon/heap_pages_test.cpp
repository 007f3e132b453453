// SPDX-License-Identifier: MIT
// When restyled runs itself again with its heap on transparent huge pages
// (daemon/include/restyle/daemon/heap_pages.hpp). The run itself is checked on
// the real executable in integration_test.cpp
// (RunsItselfAgainWithItsHeapOnHugePages).
#include "restyle/daemon/heap_pages.hpp"

#include <gtest/gtest.h>

#include <cerrno>
#include <string>

namespace restyle::daemon {
namespace {

HeapPages decide(const char* tunables, const char* opt_out = nullptr,
                 const char* ld_preload = nullptr, const char* marker = nullptr) {
  return heap_pages_decision(false, tunables, marker, opt_out, ld_preload);
}

TEST(HeapPages, AnUntouchedEnvironmentRunsAgain) {
  EXPECT_EQ(decide(nullptr), HeapPages::kReexec);
  EXPECT_EQ(decide("", "", ""), HeapPages::kReexec);
  // Other tunables, and names that only look like it, leave the choice open.
  EXPECT_EQ(decide("glibc.malloc.arena_max=2"), HeapPages::kReexec);
  EXPECT_EQ(decide("glibc.malloc.hugetlbx=0:x.glibc.malloc.hugetlb=0"), HeapPages::kReexec);
  // Only "0" opts out.
  EXPECT_EQ(decide(nullptr, "1"), HeapPages::kReexec);
}

TEST(HeapPages, WhatItAddsIsSeenOnTheSecondRun) {
  // The second run must not run again: what with_hugetlb() wrote is taken
  // for "on", whatever the user's GLIBC_TUNABLES held before.
  for (const char* before :
       {"", "glibc.malloc.arena_max=2", "a=1:b=2", "glibc.rtld.x=1:", "glibc.malloc.hugetlb=0"}) {
    const std::string after = with_hugetlb(before);
    EXPECT_EQ(after.rfind(before, 0), 0u) << "lost the user's tunables: " << after;
    EXPECT_EQ(decide(after.c_str(), nullptr, nullptr, "1"), HeapPages::kOn) << after;
  }
  EXPECT_EQ(with_hugetlb(""), "glibc.malloc.hugetlb=1");
}

TEST(HeapPages, TheUsersOwnSettingWinsAndTheLastOneCounts) {
  EXPECT_EQ(decide("glibc.malloc.hugetlb=0"), HeapPages::kUserChoice);
  EXPECT_EQ(decide("glibc.malloc.arena_max=1:glibc.malloc.hugetlb=2"), HeapPages::kUserChoice);
  // glibc applies the last setting of a tunable.
  EXPECT_EQ(decide("glibc.malloc.hugetlb=1:glibc.malloc.hugetlb=0"), HeapPages::kUserChoice);
  EXPECT_EQ(decide("glibc.malloc.hugetlb=0:glibc.malloc.hugetlb=1"), HeapPages::kOn);
  // Set to 1 by the user counts as on, even with the opt-out also set.
  EXPECT_EQ(decide("glibc.malloc.hugetlb=1", "0"), HeapPages::kOn);
  EXPECT_EQ(decide(nullptr, "0"), HeapPages::kOptedOut);
}

TEST(HeapPages, APreloadedLibraryKeepsItsProcess) {
  // valgrind's tools and heaptrack come in through LD_PRELOAD, and would be
  // left behind, or started twice, by a second exec.
  EXPECT_EQ(decide(nullptr, nullptr,
                   "/usr/libexec/valgrind/vgpreload_core-amd64-linux.so:"
                   "/usr/libexec/valgrind/vgpreload_memcheck-amd64-linux.so"),
            HeapPages::kPreloaded);
  EXPECT_EQ(decide(nullptr, nullptr, "/usr/lib/heaptrack/libheaptrack_preload.so"),
            HeapPages::kPreloaded);
}

TEST(HeapPages, OnTcmallocGlibcsTunablesAreLeftAloneUnlessAnAllocatorIsPreloaded) {
  // tcmalloc's heap is not glibc's, whatever GLIBC_TUNABLES says.
  for (const char* tunables : {static_cast<const char*>(nullptr), "", "glibc.malloc.hugetlb=1",
                               "glibc.malloc.hugetlb=0"}) {
    EXPECT_EQ(heap_pages_decision(true, tunables, nullptr, nullptr, nullptr), HeapPages::kTcmalloc)
        << (tunables ? tunables : "(unset)");
  }
  EXPECT_EQ(heap_pages_decision(true, nullptr, nullptr, "0", ""), HeapPages::kTcmalloc);
  // A preloaded library (heaptrack's hooks, another allocator) may own
  // malloc: the process is left as it is, and the log says the preload.
  EXPECT_EQ(heap_pages_decision(true, nullptr, nullptr, nullptr,
                                "/usr/lib/heaptrack/libheaptrack_preload.so"),
            HeapPages::kPreloaded);
}

TEST(HeapPages, ATunableLostOnTheWayIsNotTriedAgain) {
  // The marker without the tunable: something between the two runs (a
  // secure-mode exec, a wrapper) dropped it. A third run would loop.
  EXPECT_EQ(decide(nullptr, nullptr, nullptr, "1"), HeapPages::kDropped);
  EXPECT_EQ(decide("glibc.malloc.arena_max=2", nullptr, nullptr, "1"), HeapPages::kDropped);
  EXPECT_TRUE(heap_pages_failed({HeapPages::kDropped}));
  EXPECT_FALSE(heap_pages_failed({HeapPages::kOptedOut}));
}

TEST(HeapPages, EveryStatusHasItsOwnLogLine) {
  const HeapPages all[] = {HeapPages::kOn,          HeapPages::kThpAlways, HeapPages::kUserChoice,
                           HeapPages::kOptedOut,    HeapPages::kPreloaded, HeapPages::kSanitizer,
                           HeapPages::kSecure,      HeapPages::kNoThp,     HeapPages::kLoader,
                           HeapPages::kUnsupported, HeapPages::kDropped,   HeapPages::kExecFailed,
                           HeapPages::kTcmalloc};
  for (HeapPages a : all) {
    for (HeapPages b : all) {
      if (a != b) {
        EXPECT_NE(describe({a}), describe({b}));
      }
    }
  }
  // A failed exec names its cause.
  EXPECT_NE(describe({HeapPages::kExecFailed, ENOENT}).find("No such file"), std::string::npos);
}

}  // namespace
}  // namespace restyle::daemon
