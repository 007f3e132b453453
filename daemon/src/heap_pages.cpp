// SPDX-License-Identifier: MIT
#include "restyle/daemon/heap_pages.hpp"

#include <sys/auxv.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

// unistd.h has brought in features.h where the C library is glibc.
#if defined(__GLIBC__)
#if __GLIBC_PREREQ(2, 35)
#define RESTYLE_GLIBC_HUGETLB 1
#endif
#endif

// A sanitizer's allocator replaces glibc's heap, which the tunable is about.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define RESTYLE_OWN_ALLOCATOR 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define RESTYLE_OWN_ALLOCATOR 1
#endif
#endif

// The start of the main program's image (GNU ld, gold and lld define it).
extern "C" const char __executable_start[];

// tcmalloc's own entry point: defined where tcmalloc is linked into the
// program (restyled, daemon/CMakeLists.txt), null elsewhere.
extern "C" void* tc_malloc(std::size_t) __attribute__((weak));

namespace restyle::daemon {
namespace {

constexpr std::string_view kTunable = "glibc.malloc.hugetlb";

// Whether GLIBC_TUNABLES ("name=value:name=value...") sets the tunable, and
// to what: the last setting, which is the one glibc applies.
bool tunable_value(std::string_view tunables, std::string_view& value) noexcept {
  bool found = false;
  while (!tunables.empty()) {
    const std::size_t end = tunables.find(':');
    const std::string_view item = tunables.substr(0, end);
    const std::size_t eq = item.find('=');
    if (eq != std::string_view::npos && item.substr(0, eq) == kTunable) {
      value = item.substr(eq + 1);
      found = true;
    }
    if (end == std::string_view::npos) break;
    tunables.remove_prefix(end + 1);
  }
  return found;
}

// What only the run again needs: not built where it cannot happen.
#if defined(RESTYLE_GLIBC_HUGETLB) && !defined(RESTYLE_OWN_ALLOCATOR)
enum class ThpMode { kOff, kMadvise, kAlways };

ThpMode thp_mode() {
  std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string modes;
  if (!std::getline(in, modes)) return ThpMode::kOff;
  if (modes.find("[madvise]") != std::string::npos) return ThpMode::kMadvise;
  if (modes.find("[always]") != std::string::npos) return ThpMode::kAlways;
  return ThpMode::kOff;
}

// The path of the running program, where /proc/self/exe names the file the
// main program was mapped from: empty when restyled was started as
// `ld.so restyled ...` (the exe is then the loader, which would take the
// first option for the program to run). The program is run again by this
// path, not through /proc/self/exe, so that its process name stays its
// file's name ("restyled", not "exe") for ps, pgrep and killall.
std::string main_program_path() {
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) return {};
  exe[n] = '\0';
  const auto here = reinterpret_cast<std::uintptr_t>(__executable_start);
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    // start-end perms offset dev inode   path
    unsigned long long start = 0, end = 0;
    int path_at = 0;
    if (std::sscanf(line.c_str(), "%llx-%llx %*s %*s %*s %*s %n", &start, &end, &path_at) < 2 ||
        path_at == 0)
      continue;
    if (here < start || here >= end) continue;
    if (line.compare(static_cast<std::size_t>(path_at), std::string::npos, exe) != 0) return {};
    return exe;
  }
  return {};
}

void restore(const char* name, const std::string* value) {
  if (value)
    setenv(name, value->c_str(), 1);
  else
    unsetenv(name);
}
#endif

}  // namespace

HeapPages heap_pages_decision(bool tcmalloc_linked, const char* glibc_tunables, const char* marker,
                              const char* opt_out, const char* ld_preload) noexcept {
  const bool preloaded = ld_preload && *ld_preload;
  // An allocator preloaded over tcmalloc (heaptrack's hooks, another malloc)
  // is not tcmalloc: that case is the glibc one below.
  if (tcmalloc_linked && !preloaded) return HeapPages::kTcmalloc;
  std::string_view value;
  if (glibc_tunables && tunable_value(glibc_tunables, value))
    return value == "1" ? HeapPages::kOn : HeapPages::kUserChoice;
  if (marker) return HeapPages::kDropped;
  if (opt_out && std::string_view(opt_out) == "0") return HeapPages::kOptedOut;
  if (preloaded) return HeapPages::kPreloaded;
  return HeapPages::kReexec;
}

std::string with_hugetlb(std::string_view glibc_tunables) {
  std::string out(glibc_tunables);
  if (!out.empty() && out.back() != ':') out += ':';
  out += kTunable;
  out += "=1";
  return out;
}

HeapPagesResult heap_on_huge_pages(char** argv) noexcept {
  const char* const tunables = std::getenv("GLIBC_TUNABLES");
  const HeapPages decision =
      heap_pages_decision(tcmalloc_is_the_heap(), tunables, std::getenv(kHeapPagesMarker),
                          std::getenv("RESTYLE_HEAP_HUGE_PAGES"), std::getenv("LD_PRELOAD"));
  if (decision == HeapPages::kTcmalloc) return {decision};
#if defined(RESTYLE_OWN_ALLOCATOR)
  (void)argv;
  return {HeapPages::kSanitizer};
#elif !defined(RESTYLE_GLIBC_HUGETLB)
  (void)argv;
  return {HeapPages::kUnsupported};
#else
  if (decision != HeapPages::kReexec) return {decision};
  // glibc ignores the tunables of a secure-mode program, so another run
  // would find nothing new.
  if (getauxval(AT_SECURE) != 0) return {HeapPages::kSecure};
  try {
    // glibc acts on the tunable in the "madvise" mode only.
    switch (thp_mode()) {
      case ThpMode::kOff:
        return {HeapPages::kNoThp};
      case ThpMode::kAlways:
        return {HeapPages::kThpAlways};
      case ThpMode::kMadvise:
        break;
    }
    // A program replaced on disk since it started reads "PATH (deleted)"
    // here; the exec then fails, and the process goes on as it was.
    const std::string path = main_program_path();
    if (path.empty()) return {HeapPages::kLoader};
    const std::string previous = tunables ? tunables : "";
    if (setenv("GLIBC_TUNABLES", with_hugetlb(previous).c_str(), 1) != 0 ||
        setenv(kHeapPagesMarker, "1", 1) != 0) {
      const int error = errno;
      restore("GLIBC_TUNABLES", tunables ? &previous : nullptr);
      unsetenv(kHeapPagesMarker);
      return {HeapPages::kExecFailed, error};
    }
    execv(path.c_str(), argv);
    const int error = errno;  // still here: the exec failed
    restore("GLIBC_TUNABLES", tunables ? &previous : nullptr);
    unsetenv(kHeapPagesMarker);
    return {HeapPages::kExecFailed, error};
  } catch (...) {
    // Out of memory this early: go on with the heap as it is.
    return {HeapPages::kExecFailed, ENOMEM};
  }
#endif
}

std::string describe(const HeapPagesResult& result) {
  switch (result.status) {
    case HeapPages::kOn:
      return "heap on transparent huge pages (GLIBC_TUNABLES glibc.malloc.hugetlb=1)";
    case HeapPages::kThpAlways:
      return "heap on transparent huge pages (the kernel's mode is \"always\")";
    case HeapPages::kUserChoice:
      return "heap pages as GLIBC_TUNABLES sets glibc.malloc.hugetlb";
    case HeapPages::kOptedOut:
      return "heap on ordinary pages (RESTYLE_HEAP_HUGE_PAGES=0)";
    case HeapPages::kPreloaded:
      return "heap on ordinary pages: LD_PRELOAD is set, so restyled does not run itself again";
    case HeapPages::kSanitizer:
      return "heap pages left to the sanitizer's allocator";
    case HeapPages::kTcmalloc:
      return "heap is tcmalloc's, which restyled is linked with (glibc.malloc.hugetlb is for "
             "glibc's heap)";
    case HeapPages::kSecure:
      return "heap on ordinary pages: glibc ignores GLIBC_TUNABLES in a set-user-ID or "
             "capability program";
    case HeapPages::kNoThp:
      return "heap on ordinary pages: transparent huge pages are off in this kernel";
    case HeapPages::kLoader:
      return "heap on ordinary pages: started through the dynamic loader";
    case HeapPages::kUnsupported:
      return "heap on ordinary pages: needs glibc 2.35 or later";
    case HeapPages::kDropped:
      return "heap on ordinary pages: restyled ran itself again with glibc.malloc.hugetlb=1 in "
             "GLIBC_TUNABLES, and the variable did not arrive";
    case HeapPages::kExecFailed:
      return std::string("heap on ordinary pages: could not run itself again: ") +
             std::strerror(result.error);
    case HeapPages::kReexec:
      break;
  }
  return "heap pages: undecided";
}

bool tcmalloc_is_the_heap() noexcept { return &tc_malloc != nullptr; }

bool heap_pages_failed(const HeapPagesResult& result) noexcept {
  return result.status == HeapPages::kDropped || result.status == HeapPages::kExecFailed;
}

}  // namespace restyle::daemon
