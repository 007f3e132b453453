// SPDX-License-Identifier: MIT
// The daemon's subject slab (daemon/include/restyle/daemon/slab.hpp): objects
// packed in 2 MB chunks, 64-byte aligned, slots reused, constructors and
// destructors run once each.
#include "restyle/daemon/slab.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace restyle::daemon {
namespace {

int g_alive = 0;

// About the daemon's Subject: 648 bytes, with a heap-owning member.
struct Thing {
  explicit Thing(int v, bool fail = false) : value(v), label(std::to_string(v) + "-thing-label") {
    if (fail) throw std::runtime_error("refused");
    ++g_alive;
  }
  ~Thing() { --g_alive; }
  int value;
  std::string label;
  char pad[608] = {};
};
// Not a multiple of 64, so the slots' rounding is tested.
static_assert(sizeof(Thing) % 64 != 0);

std::uintptr_t address(const void* p) { return reinterpret_cast<std::uintptr_t>(p); }

TEST(Slab, PacksObjectsAlignedAndApartInTwoMegabyteChunks) {
  Slab<Thing> slab;
  const std::size_t stride = (sizeof(Thing) + 63) / 64 * 64;
  const std::size_t per_chunk = SlabSlots::kChunkBytes / stride;
  const int n = static_cast<int>(2 * per_chunk + 10);  // into a third chunk
  std::vector<Thing*> made;
  for (int i = 0; i < n; ++i) made.push_back(slab.make(i));
  EXPECT_EQ(slab.chunks(), 3u);
  EXPECT_EQ(g_alive, n);
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(address(made[static_cast<std::size_t>(i)]) % 64, 0u) << i;
    EXPECT_EQ(made[static_cast<std::size_t>(i)]->value, i);
  }
  // The first chunk's objects one stride apart, side by side.
  for (std::size_t i = 1; i < per_chunk; ++i)
    EXPECT_EQ(address(made[i]) - address(made[i - 1]), stride) << i;
  // No two objects overlap, across chunks too.
  std::vector<std::uintptr_t> sorted;
  for (Thing* t : made) sorted.push_back(address(t));
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 1; i < sorted.size(); ++i)
    EXPECT_GE(sorted[i] - sorted[i - 1], sizeof(Thing));
  for (Thing* t : made) slab.destroy(t);
  EXPECT_EQ(g_alive, 0);
}

TEST(Slab, AFreedSlotIsReusedBeforeANewOne) {
  Slab<Thing> slab;
  Thing* a = slab.make(1);
  Thing* b = slab.make(2);
  slab.destroy(a);
  EXPECT_EQ(g_alive, 1);
  Thing* c = slab.make(3);
  EXPECT_EQ(c, a);
  EXPECT_EQ(c->value, 3);
  EXPECT_EQ(b->value, 2);
  slab.destroy(b);
  slab.destroy(c);
  slab.destroy(nullptr);  // as delete does
  EXPECT_EQ(g_alive, 0);
  EXPECT_EQ(slab.chunks(), 1u);
}

TEST(Slab, AConstructorThatThrowsGivesItsSlotBack) {
  Slab<Thing> slab;
  Thing* a = slab.make(1);
  slab.destroy(a);
  EXPECT_THROW(slab.make(2, true), std::runtime_error);
  EXPECT_EQ(g_alive, 0);
  Thing* b = slab.make(3);
  EXPECT_EQ(b, a) << "the slot the failed construction took is free again";
  slab.destroy(b);
}

TEST(Slab, WorksAsAUniquePtrDeleter) {
  Slab<Thing> slab;
  {
    std::vector<std::unique_ptr<Thing, Slab<Thing>::Delete>> v;
    for (int i = 0; i < 100; ++i) v.emplace_back(slab.make(i), Slab<Thing>::Delete{&slab});
    v.erase(v.begin() + 10, v.begin() + 60);
    EXPECT_EQ(g_alive, 50);
  }
  EXPECT_EQ(g_alive, 0);
}

TEST(Slab, ASmallObjectStillHasALineOfItsOwn) {
  Slab<std::uint32_t> slab;
  std::vector<std::uint32_t*> made;
  for (std::uint32_t i = 0; i < 100; ++i) made.push_back(slab.make(i));
  for (std::size_t i = 0; i < made.size(); ++i) {
    EXPECT_EQ(address(made[i]) % 64, 0u) << i;
    if (i > 0) {
      EXPECT_EQ(address(made[i]) - address(made[i - 1]), 64u) << i;
    }
    EXPECT_EQ(*made[i], i);
  }
  for (std::uint32_t* p : made) slab.destroy(p);
}

#if defined(__SANITIZE_ADDRESS__)
TEST(SlabDeathTest, ReadingADestroyedObjectIsCaughtByAddressSanitizer) {
  Slab<Thing> slab;
  Thing* a = slab.make(1);
  Thing* keep = slab.make(2);
  slab.destroy(a);
  const volatile char* stale = a->pad;
  EXPECT_DEATH((void)stale[100], "use-after-poison");
  slab.destroy(keep);
}
#endif

struct Huge {
  char bytes[3 << 20];
};

TEST(Slab, AnObjectLargerThanAChunkGetsAChunkOfItsOwn) {
  Slab<Huge> slab;
  Huge* a = slab.make();
  Huge* b = slab.make();
  EXPECT_EQ(slab.chunks(), 2u);
  EXPECT_GE(std::max(address(a), address(b)) - std::min(address(a), address(b)), sizeof(Huge));
  a->bytes[sizeof(Huge) - 1] = 1;  // the whole object is ours (ASan would say otherwise)
  b->bytes[0] = 2;
  slab.destroy(a);
  slab.destroy(b);
}

}  // namespace
}  // namespace restyle::daemon
