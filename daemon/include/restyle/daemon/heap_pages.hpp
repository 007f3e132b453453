// SPDX-License-Identifier: MIT
// restyled's heap on transparent huge pages.
//
// Each frame reads its subject's filter state, whose arrays are ordinary heap
// blocks: at a thousand subjects they are spread over more 4 KB pages than
// the TLB holds, and the read-ahead's prefetch of them waited for page walks
// (docs/BENCHMARKS.md, stop 15). glibc (2.35 and later) puts its heap on
// transparent huge pages when the tunable glibc.malloc.hugetlb is 1, but reads
// tunables only as a program starts; so restyled, first thing, runs itself
// again with it set.
#pragma once

#include <string>
#include <string_view>

namespace restyle::daemon {

enum class HeapPages {
  kOn,           // this process runs with glibc.malloc.hugetlb=1
  kUserChoice,   // GLIBC_TUNABLES sets glibc.malloc.hugetlb to another value
  kOptedOut,     // RESTYLE_HEAP_HUGE_PAGES=0
  kNoThp,        // the kernel's transparent huge pages are off ("never") or absent
  kUnsupported,  // not glibc 2.35 or later
  kValgrind,     // under valgrind, whose tools a new exec would leave
  kExecFailed,   // the exec itself failed; the process goes on as it was
  kReexec,       // what to do: run again with the tunable added
};

// What the process should do, from its environment alone (kOn, kUserChoice,
// kOptedOut, kValgrind or kReexec): GLIBC_TUNABLES, RESTYLE_HEAP_HUGE_PAGES,
// LD_PRELOAD; a null pointer is an unset variable.
HeapPages heap_pages_decision(const char* glibc_tunables, const char* opt_out,
                              const char* ld_preload) noexcept;

// GLIBC_TUNABLES with glibc.malloc.hugetlb=1 added to what it already sets.
std::string with_hugetlb(std::string_view glibc_tunables);

// Call first in main(), before any thread starts. Returns kReexec never: on
// that decision it execs /proc/self/exe with the same arguments (same pid) and
// returns only if the exec failed (kExecFailed). The other values say why the
// heap is, or is not, on huge pages, for the log.
HeapPages heap_on_huge_pages(char** argv) noexcept;

// One line for the log about `status`.
const char* describe(HeapPages status) noexcept;

}  // namespace restyle::daemon
