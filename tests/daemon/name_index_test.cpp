// SPDX-License-Identifier: MIT
// The daemon's subject index (daemon/include/restyle/daemon/name_index.hpp)
// against std::unordered_map, and the cases its deletion has to get right.
#include "restyle/daemon/name_index.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

namespace restyle::daemon {
namespace {

struct Named {
  std::string name;
};

TEST(NameIndex, EmptyFindsNothing) {
  NameIndex<Named> index;
  EXPECT_EQ(index.find("alice"), nullptr);
  EXPECT_EQ(index.guess(NameIndex<Named>::hash("alice")), nullptr);
  EXPECT_FALSE(index.erase("alice"));
  EXPECT_EQ(index.size(), 0u);
}

TEST(NameIndex, FindsWhatWasInsertedAndForgetsWhatWasErased) {
  NameIndex<Named> index;
  Named a{"alice"}, b{"bob"};
  index.insert(a.name, &a);
  index.insert(b.name, &b);
  EXPECT_EQ(index.find("alice"), &a);
  EXPECT_EQ(index.find("bob"), &b);
  EXPECT_EQ(index.find("alic"), nullptr);
  EXPECT_EQ(index.find(""), nullptr);
  EXPECT_EQ(index.guess(NameIndex<Named>::hash("bob")), &b);
  EXPECT_TRUE(index.erase("alice"));
  EXPECT_FALSE(index.erase("alice"));
  EXPECT_EQ(index.find("alice"), nullptr);
  EXPECT_EQ(index.find("bob"), &b);
  EXPECT_EQ(index.size(), 1u);
}

// Random inserts, erases and lookups of names drawn from a small pool (so
// that runs of collisions form and get cut), checked after every step
// against std::unordered_map, through several growths of the table.
TEST(NameIndex, AgreesWithUnorderedMapThroughInsertsAndErases) {
  std::mt19937 rng(7);
  std::vector<std::unique_ptr<Named>> pool;
  for (int i = 0; i < 3000; ++i)
    pool.push_back(std::make_unique<Named>(Named{"subject" + std::to_string(i * 7919 % 10007)}));
  NameIndex<Named> index;
  std::unordered_map<std::string, Named*> model;
  std::uniform_int_distribution<std::size_t> pick(0, pool.size() - 1);
  std::size_t steps = 0, hits = 0;
  for (int round = 0; round < 60000; ++round) {
    Named* n = pool[pick(rng)].get();
    const bool present = model.count(n->name) != 0;
    // Grow to about 1,500 entries, then churn around that size.
    const bool insert = !present && (model.size() < 1500 || rng() % 2 == 0);
    if (insert) {
      index.insert(n->name, n);
      model[n->name] = n;
    } else if (present && rng() % 3 != 0) {
      ASSERT_TRUE(index.erase(n->name));
      model.erase(n->name);
    }
    ASSERT_EQ(index.size(), model.size());
    // A handful of lookups, present and absent, after every step.
    for (int k = 0; k < 4; ++k) {
      const Named* q = pool[pick(rng)].get();
      const auto it = model.find(q->name);
      const Named* want = it == model.end() ? nullptr : it->second;
      ASSERT_EQ(index.find(q->name), want) << q->name << " at step " << round;
      hits += want != nullptr;
    }
    ++steps;
  }
  // Every entry left is found, and the guess for it is itself (no two pool
  // names share a 64-bit hash).
  for (const auto& [name, value] : model) {
    ASSERT_EQ(index.find(name), value);
    EXPECT_EQ(index.guess(NameIndex<Named>::hash(name)), value);
  }
  EXPECT_GT(hits, steps);  // the lookups did find things, not only misses
}

// Deleting from the middle of a run must keep every later member of the run
// reachable, including one that wrapped around the end of the table.
TEST(NameIndex, EraseInsideRunsThatWrapKeepsTheRestReachable) {
  // Names whose home slot, in a table of 16, is 15: their runs wrap to 0.
  std::vector<std::unique_ptr<Named>> wrap;
  for (int i = 0; wrap.size() < 4; ++i) {
    auto n = std::make_unique<Named>(Named{"w" + std::to_string(i)});
    if ((NameIndex<Named>::hash(n->name) & 15) == 15) wrap.push_back(std::move(n));
  }
  for (std::size_t victim = 0; victim < wrap.size(); ++victim) {
    NameIndex<Named> index;  // 4 entries: the table stays at 16 slots
    for (const auto& n : wrap) index.insert(n->name, n.get());
    ASSERT_TRUE(index.erase(wrap[victim]->name));
    for (std::size_t i = 0; i < wrap.size(); ++i)
      EXPECT_EQ(index.find(wrap[i]->name), i == victim ? nullptr : wrap[i].get())
          << "after erasing " << victim;
  }
}

}  // namespace
}  // namespace restyle::daemon
