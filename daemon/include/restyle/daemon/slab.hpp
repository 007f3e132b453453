// SPDX-License-Identifier: MIT
// Objects of one type packed side by side in 2 MB chunks, each chunk on a
// transparent huge page where the kernel grants one (madvise): the daemon's
// subjects. Allocated one by one, a thousand subjects lay among their own
// cold strings over thousands of pages, and the read-ahead's first prefetch
// of each frame's subject waited for a page walk (docs/BENCHMARKS.md,
// stop 14); here a thousand share one huge page (172 ordinary pages when
// the kernel grants none). A granted huge page is resident whole: 2 MB for
// the first subject already.
//
// Slots are 64-byte aligned and a multiple of 64 bytes (an object's first
// line is its own). A freed slot is reused first, and under AddressSanitizer
// it is poisoned until then. Chunks (mapped directly, 2 MB aligned) are kept
// until the slab goes, which must be after every object made from it. Not
// thread-safe.
#pragma once

#include <cstddef>
#include <new>
#include <utility>
#include <vector>

namespace restyle::daemon {

// The untyped part: slots (the object's size rounded up to a multiple of
// 64 bytes) in 2 MB chunks.
class SlabSlots {
 public:
  static constexpr std::size_t kChunkBytes = std::size_t{2} << 20;

  explicit SlabSlots(std::size_t object_bytes) noexcept;
  SlabSlots(const SlabSlots&) = delete;
  SlabSlots& operator=(const SlabSlots&) = delete;
  ~SlabSlots();

  // A slot of slot_bytes(), 64-byte aligned; throws std::bad_alloc.
  void* take();
  void give_back(void* slot) noexcept;

  std::size_t chunks() const noexcept { return chunks_.size(); }

 private:
  struct Free {
    Free* next;
  };
  struct Chunk {
    char* base;
    std::size_t bytes;
  };
  std::size_t slot_bytes_;
  std::vector<Chunk> chunks_;
  std::size_t live_ = 0;  // slots taken and not given back
  Free* free_ = nullptr;
  char* unused_ = nullptr;  // the newest chunk's first slot never handed out
  char* end_ = nullptr;     // the end of the newest chunk's slots
};

template <class T>
class Slab {
 public:
  static_assert(alignof(T) <= 64, "a slot is 64-byte aligned");

  // Destroys a T made by the slab and frees its slot (a unique_ptr deleter).
  struct Delete {
    explicit Delete(Slab* s) noexcept : slab(s) {}
    void operator()(T* p) const noexcept { slab->destroy(p); }
    Slab* slab;
  };

  Slab() noexcept : slots_(sizeof(T)) {}

  template <class... Args>
  T* make(Args&&... args) {
    void* p = slots_.take();
    try {
      return ::new (p) T(std::forward<Args>(args)...);
    } catch (...) {
      slots_.give_back(p);
      throw;
    }
  }
  void destroy(T* p) noexcept {
    if (!p) return;
    p->~T();
    slots_.give_back(p);
  }

  std::size_t chunks() const noexcept { return slots_.chunks(); }

 private:
  SlabSlots slots_;
};

}  // namespace restyle::daemon
