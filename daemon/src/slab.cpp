// SPDX-License-Identifier: MIT
#include "restyle/daemon/slab.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cassert>
#include <cstdint>

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/asan_interface.h>
#define RESTYLE_POISON(p, n) ASAN_POISON_MEMORY_REGION(p, n)
#define RESTYLE_UNPOISON(p, n) ASAN_UNPOISON_MEMORY_REGION(p, n)
#else
#define RESTYLE_POISON(p, n) ((void)(p), (void)(n))
#define RESTYLE_UNPOISON(p, n) ((void)(p), (void)(n))
#endif

namespace restyle::daemon {

SlabSlots::SlabSlots(std::size_t object_bytes) noexcept
    : slot_bytes_((std::max<std::size_t>(object_bytes, sizeof(Free)) + 63) / 64 * 64) {}

SlabSlots::~SlabSlots() {
  assert(live_ == 0 && "every object of a slab is destroyed before the slab");
  for (const Chunk& c : chunks_) {
    RESTYLE_UNPOISON(c.base, c.bytes);
    ::munmap(c.base, c.bytes);
  }
}

void* SlabSlots::take() {
  if (free_) {
    Free* f = free_;
    RESTYLE_UNPOISON(f, slot_bytes_);
    free_ = f->next;
    ++live_;
    return f;
  }
  if (unused_ == end_) {
    // An object larger than a chunk would never fit: one chunk of its own
    // size then (not in this daemon, whose subjects are under 1 KB).
    const std::size_t bytes =
        (std::max(slot_bytes_, kChunkBytes) + kChunkBytes - 1) / kChunkBytes * kChunkBytes;
    if (chunks_.size() == chunks_.capacity()) chunks_.reserve(2 * chunks_.size() + 1);
    // Mapped with a chunk's worth to spare, then trimmed to a 2 MB boundary
    // at both ends: a huge page can only back an aligned 2 MB range.
    const std::size_t mapped = bytes + kChunkBytes;
    void* m = ::mmap(nullptr, mapped, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (m == MAP_FAILED) throw std::bad_alloc();
    const auto at = reinterpret_cast<std::uintptr_t>(m);
    const std::uintptr_t aligned = (at + kChunkBytes - 1) / kChunkBytes * kChunkBytes;
    char* const base = reinterpret_cast<char*>(aligned);
    if (aligned > at) ::munmap(m, aligned - at);
    const std::size_t tail = at + mapped - (aligned + bytes);
    if (tail > 0) ::munmap(base + bytes, tail);
#ifdef MADV_HUGEPAGE
    // Only advice: without transparent huge pages the chunk is still dense.
    (void)::madvise(base, bytes, MADV_HUGEPAGE);
#endif
    chunks_.push_back({base, bytes});
    unused_ = base;
    end_ = unused_ + bytes / slot_bytes_ * slot_bytes_;
    RESTYLE_POISON(base, bytes);
  }
  void* p = unused_;
  unused_ += slot_bytes_;
  RESTYLE_UNPOISON(p, slot_bytes_);
  ++live_;
  return p;
}

void SlabSlots::give_back(void* slot) noexcept {
  free_ = ::new (slot) Free{free_};
  // The rest of a freed slot is out of bounds for AddressSanitizer, as freed
  // heap memory would be: a stale Subject pointer is still caught.
  RESTYLE_POISON(static_cast<char*>(slot) + sizeof(Free), slot_bytes_ - sizeof(Free));
  --live_;
}

}  // namespace restyle::daemon
