// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>

namespace restyle {

// Prefetches every 64-byte line of [p, p + bytes), for writing (kWrite = 1)
// or reading, its last line included (an object need not start on a line).
// Always inlined: GCC 12 at -O1 and -O2 finds a separate copy free of side
// effects (its prefetches count for nothing) and deletes the calls, so the
// filter state's lines behind its pointers were once never prefetched at all
// (docs/BENCHMARKS.md, stop 13; tests/tools/prefetch_emitted_test.sh).
template <int kWrite>
__attribute__((always_inline)) inline void prefetch_lines(const void* p,
                                                          std::size_t bytes) noexcept {
  const char* b = static_cast<const char*>(p);
  for (std::size_t i = 0; i < bytes; i += 64) __builtin_prefetch(b + i, kWrite, 3);
  if (bytes > 0) __builtin_prefetch(b + bytes - 1, kWrite, 3);
}

}  // namespace restyle
