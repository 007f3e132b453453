// SPDX-License-Identifier: MIT
// restyled's heap on transparent huge pages.
//
// Each frame reads its subject's filter state, whose arrays are ordinary heap
// blocks: at a thousand subjects they are spread over more 4 KB pages than
// the TLB holds, and the read-ahead's prefetch of them waited for page walks
// (docs/BENCHMARKS.md, stop 15). glibc (2.35 and later) puts its heap on
// transparent huge pages when the tunable glibc.malloc.hugetlb is 1 and the
// kernel's mode is "madvise", but reads tunables only as a program starts; so
// restyled, before anything else it does, runs itself again with it set.
#pragma once

#include <string>
#include <string_view>

namespace restyle::daemon {

enum class HeapPages {
  kOn,           // this process runs with glibc.malloc.hugetlb=1
  kThpAlways,    // the kernel puts the heap on huge pages by itself (mode "always")
  kUserChoice,   // GLIBC_TUNABLES sets glibc.malloc.hugetlb to another value
  kOptedOut,     // RESTYLE_HEAP_HUGE_PAGES=0
  kPreloaded,    // LD_PRELOAD is set (valgrind, heaptrack, an allocator): left alone
  kSanitizer,    // built with a sanitizer, whose allocator is not glibc's
  kTcmalloc,     // restyled's heap is tcmalloc's (linked in, nothing preloaded), not glibc's
  kSecure,       // set-user-ID or with file capabilities: glibc drops the tunables
  kNoThp,        // the kernel's transparent huge pages are off ("never") or absent
  kLoader,       // started through the dynamic loader: /proc/self/exe is not restyled
  kUnsupported,  // not glibc 2.35 or later
  kDropped,      // ran again, and the tunable did not arrive: not tried a third time
  kExecFailed,   // the exec failed (HeapPagesResult::error); the process goes on as it was
  kReexec,       // what to do: run again with the tunable added
};

struct HeapPagesResult {
  HeapPages status = HeapPages::kUnsupported;
  int error = 0;  // errno of a failed exec
};

// The environment variable set before running again; seen without the
// tunable on the second run, it means the tunable was dropped (kDropped).
inline constexpr const char* kHeapPagesMarker = "RESTYLE_HEAP_PAGES_RAN_AGAIN";

// What the process should do (kTcmalloc, kOn, kUserChoice, kDropped,
// kOptedOut, kPreloaded or kReexec), from whether tcmalloc is linked in
// (tcmalloc_is_the_heap()) and its environment: GLIBC_TUNABLES,
// kHeapPagesMarker, RESTYLE_HEAP_HUGE_PAGES and LD_PRELOAD; a null pointer
// is an unset variable.
HeapPages heap_pages_decision(bool tcmalloc_linked, const char* glibc_tunables, const char* marker,
                              const char* opt_out, const char* ld_preload) noexcept;

// GLIBC_TUNABLES with glibc.malloc.hugetlb=1 added after what it already sets
// (glibc takes the last setting of a tunable).
std::string with_hugetlb(std::string_view glibc_tunables);

// Call first in main(), before any thread starts. Never returns kReexec: on
// that decision it execs the running program's file (the path /proc/self/exe
// names) with the same arguments (same pid) and returns only if it could not
// (kExecFailed). The other values say why
// the heap is, or is not, on huge pages, for the log.
HeapPagesResult heap_on_huge_pages(char** argv) noexcept;

// One line for the log about `result`.
std::string describe(const HeapPagesResult& result);

// Whether `result` is worth a warning: a run again that failed or lost its
// tunable.
bool heap_pages_failed(const HeapPagesResult& result) noexcept;

// Whether tcmalloc is linked into this program (restyled is, where the build
// found it: daemon/CMakeLists.txt), so that malloc is tcmalloc's.
bool tcmalloc_is_the_heap() noexcept;

}  // namespace restyle::daemon
