// SPDX-License-Identifier: MIT
#include "restyle/daemon/heap_pages.hpp"

#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <string>

// unistd.h has brought in features.h where the C library is glibc.
#if defined(__GLIBC__)
#if __GLIBC_PREREQ(2, 35)
#define RESTYLE_GLIBC_HUGETLB 1
#endif
#endif

namespace restyle::daemon {
namespace {

constexpr std::string_view kTunable = "glibc.malloc.hugetlb";

// Whether GLIBC_TUNABLES ("name=value:name=value...") sets the tunable, and
// to what.
bool tunable_value(std::string_view tunables, std::string_view& value) noexcept {
  while (!tunables.empty()) {
    const std::size_t end = tunables.find(':');
    const std::string_view item = tunables.substr(0, end);
    const std::size_t eq = item.find('=');
    if (eq != std::string_view::npos && item.substr(0, eq) == kTunable) {
      value = item.substr(eq + 1);
      return true;
    }
    if (end == std::string_view::npos) break;
    tunables.remove_prefix(end + 1);
  }
  return false;
}

// Whether the kernel would grant a huge page to a region advised
// MADV_HUGEPAGE: its mode is "always" or "madvise", not "never".
bool thp_available() {
  std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string modes;
  if (!std::getline(in, modes)) return false;
  return modes.find("[never]") == std::string::npos;
}

}  // namespace

HeapPages heap_pages_decision(const char* glibc_tunables, const char* opt_out,
                              const char* ld_preload) noexcept {
  std::string_view value;
  if (glibc_tunables && tunable_value(glibc_tunables, value))
    return value == "1" ? HeapPages::kOn : HeapPages::kUserChoice;
  if (opt_out && std::string_view(opt_out) == "0") return HeapPages::kOptedOut;
  if (ld_preload && std::string_view(ld_preload).find("vgpreload") != std::string_view::npos)
    return HeapPages::kValgrind;
  return HeapPages::kReexec;
}

std::string with_hugetlb(std::string_view glibc_tunables) {
  std::string out(glibc_tunables);
  if (!out.empty()) out += ':';
  out += kTunable;
  out += "=1";
  return out;
}

HeapPages heap_on_huge_pages(char** argv) noexcept {
#if defined(RESTYLE_GLIBC_HUGETLB)
  const char* const old = std::getenv("GLIBC_TUNABLES");
  const HeapPages decision =
      heap_pages_decision(old, std::getenv("RESTYLE_HEAP_HUGE_PAGES"), std::getenv("LD_PRELOAD"));
  if (decision != HeapPages::kReexec) return decision;
  try {
    if (!thp_available()) return HeapPages::kNoThp;
    const std::string previous = old ? old : "";
    const bool had = old != nullptr;
    if (setenv("GLIBC_TUNABLES", with_hugetlb(previous).c_str(), 1) != 0)
      return HeapPages::kExecFailed;
    execv("/proc/self/exe", argv);
    // Still here: the exec failed. The environment is put back as it was.
    if (had)
      setenv("GLIBC_TUNABLES", previous.c_str(), 1);
    else
      unsetenv("GLIBC_TUNABLES");
  } catch (...) {
    // Out of memory this early: go on with the ordinary heap.
  }
  return HeapPages::kExecFailed;
#else
  (void)argv;
  return HeapPages::kUnsupported;
#endif
}

const char* describe(HeapPages status) noexcept {
  switch (status) {
    case HeapPages::kOn:
      return "heap on transparent huge pages (GLIBC_TUNABLES glibc.malloc.hugetlb=1)";
    case HeapPages::kUserChoice:
      return "heap pages as GLIBC_TUNABLES sets glibc.malloc.hugetlb";
    case HeapPages::kOptedOut:
      return "heap on ordinary pages (RESTYLE_HEAP_HUGE_PAGES=0)";
    case HeapPages::kNoThp:
      return "heap on ordinary pages: transparent huge pages are off in this kernel";
    case HeapPages::kUnsupported:
      return "heap on ordinary pages: needs glibc 2.35 or later";
    case HeapPages::kValgrind:
      return "heap on ordinary pages: running under valgrind";
    case HeapPages::kExecFailed:
      return "heap on ordinary pages: could not run /proc/self/exe again";
    case HeapPages::kReexec:
      break;
  }
  return "heap pages: undecided";
}

}  // namespace restyle::daemon
