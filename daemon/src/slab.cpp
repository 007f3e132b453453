// SPDX-License-Identifier: MIT
#include "restyle/daemon/slab.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cstdlib>

namespace restyle::daemon {

SlabSlots::SlabSlots(std::size_t object_bytes) noexcept
    : slot_bytes_((std::max<std::size_t>(object_bytes, sizeof(Free)) + 63) / 64 * 64) {}

SlabSlots::~SlabSlots() {
  for (void* c : chunks_) std::free(c);
}

void* SlabSlots::take() {
  if (free_) {
    Free* f = free_;
    free_ = f->next;
    return f;
  }
  if (unused_ == end_) {
    // An object larger than a chunk would never fit: one chunk of its own
    // size then (not in this daemon, whose subjects are under 1 KB).
    const std::size_t bytes = slot_bytes_ > kChunkBytes ? slot_bytes_ : kChunkBytes;
    chunks_.reserve(chunks_.size() + 1);
    void* c =
        std::aligned_alloc(kChunkBytes, (bytes + kChunkBytes - 1) / kChunkBytes * kChunkBytes);
    if (!c) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
    // Only advice: without transparent huge pages the chunk is still dense.
    (void)::madvise(c, bytes, MADV_HUGEPAGE);
#endif
    chunks_.push_back(c);
    unused_ = static_cast<char*>(c);
    end_ = unused_ + bytes / slot_bytes_ * slot_bytes_;
  }
  void* p = unused_;
  unused_ += slot_bytes_;
  return p;
}

void SlabSlots::give_back(void* slot) noexcept { free_ = ::new (slot) Free{free_}; }

}  // namespace restyle::daemon
