// SPDX-License-Identifier: MIT
// The daemon's subject lookup: names to values in one flat array (open
// addressing, linear probing, deletion by backward shift). A frame of any of
// a thousand subjects finds its state with one probe into a table that stays
// in the cache, where std::unordered_map followed a bucket into a node and
// then into the key, three cache misses a frame (docs/BENCHMARKS.md, stop 10).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string_view>
#include <utility>
#include <vector>

namespace restyle::daemon {

template <class T>
class NameIndex {
 public:
  static std::uint64_t hash(std::string_view key) noexcept {
    return std::hash<std::string_view>{}(key);
  }

  std::size_t size() const noexcept { return size_; }

  // The value stored under `key`, or nullptr.
  T* find(std::string_view key) const noexcept { return find(key, hash(key)); }
  T* find(std::string_view key, std::uint64_t h) const noexcept {
    if (slots_.empty()) return nullptr;
    for (std::size_t i = h & mask_;; i = (i + 1) & mask_) {
      const Slot& s = slots_[i];
      if (!s.value) return nullptr;
      if (s.hash == h && s.key == key) return s.value;
    }
  }

  // The first value whose key hashes to `h`, found without reading any key
  // (which may not be in the cache): a guess to prefetch, never to use.
  T* guess(std::uint64_t h) const noexcept {
    if (slots_.empty()) return nullptr;
    for (std::size_t i = h & mask_;; i = (i + 1) & mask_) {
      const Slot& s = slots_[i];
      if (!s.value || s.hash == h) return s.value;
    }
  }

  // Stores `value` under `key`, which must not be present and must stay valid
  // and unchanged while it is (it views the value's own name). May allocate
  // (std::bad_alloc, with the index unchanged).
  void insert(std::string_view key, T* value) {
    if ((size_ + 1) * 2 > slots_.size()) grow();
    place(Slot{hash(key), value, key});
    ++size_;
  }

  // Removes `key`; false if it was not there.
  bool erase(std::string_view key) noexcept {
    if (slots_.empty()) return false;
    const std::uint64_t h = hash(key);
    std::size_t i = h & mask_;
    for (;; i = (i + 1) & mask_) {
      if (!slots_[i].value) return false;
      if (slots_[i].hash == h && slots_[i].key == key) break;
    }
    // Backward shift: every later entry of the run that may sit in the hole
    // (its home is not between the hole and itself) moves into it.
    for (std::size_t j = (i + 1) & mask_; slots_[j].value; j = (j + 1) & mask_) {
      const std::size_t home = slots_[j].hash & mask_;
      if (((j - home) & mask_) >= ((j - i) & mask_)) {
        slots_[i] = slots_[j];
        i = j;
      }
    }
    slots_[i] = Slot{};
    --size_;
    return true;
  }

 private:
  struct Slot {
    std::uint64_t hash = 0;
    T* value = nullptr;  // nullptr: empty
    std::string_view key;
  };

  void place(const Slot& s) noexcept {
    std::size_t i = s.hash & mask_;
    while (slots_[i].value) i = (i + 1) & mask_;
    slots_[i] = s;
  }

  void grow() {
    std::vector<Slot> old(slots_.empty() ? 16 : 2 * slots_.size());
    old.swap(slots_);
    mask_ = slots_.size() - 1;
    for (const Slot& s : old)
      if (s.value) place(s);
  }

  std::vector<Slot> slots_;
  std::size_t mask_ = 0;
  std::size_t size_ = 0;
};

}  // namespace restyle::daemon
