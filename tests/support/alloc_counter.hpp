// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>

namespace restyle::test {

// Heap allocations made by the calling thread so far, counted by the
// replacement global operator new family in alloc_counter.cpp (every
// throwing, nothrow, array and aligned form). Only an executable that links
// alloc_counter.cpp counts; the shared test support library does not, so that
// no other test has its allocator replaced. Does not allocate.
std::int64_t thread_allocation_count() noexcept;

// Counts the calling thread's allocations from construction on:
//   AllocationCounter allocs;
//   ... code under test ...
//   EXPECT_EQ(allocs.count(), 0);
// Per thread, so allocations by GoogleTest or other threads do not count.
class AllocationCounter {
 public:
  AllocationCounter() noexcept : start_(thread_allocation_count()) {}
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;

  // Allocations since construction.
  std::int64_t count() const noexcept { return thread_allocation_count() - start_; }

 private:
  std::int64_t start_;
};

}  // namespace restyle::test
