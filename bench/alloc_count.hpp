// SPDX-License-Identifier: MIT
// Heap allocations of the calling thread, counted by the operator new
// replacement in alloc_count.cpp (linked into the benchmark programs only).
#pragma once

#include <cstdint>

namespace restyle::bench {

std::uint64_t allocations() noexcept;

}  // namespace restyle::bench
