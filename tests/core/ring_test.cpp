// dvs::Ring: the last N items, oldest first, in slots that are reused.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "dvs/ring.hpp"

namespace dvs::test {
namespace {

std::vector<int> items(const Ring<int>& r) { return std::vector<int>(r.begin(), r.end()); }

TEST(Ring, KeepsTheLastItemsOldestFirst) {
  Ring<int> r(3);
  EXPECT_TRUE(r.empty());
  EXPECT_EQ(r.capacity(), 3);
  r.pushBack() = 1;
  r.pushBack() = 2;
  EXPECT_EQ(items(r), (std::vector<int>{1, 2}));
  EXPECT_EQ(r.back(), 2);
  for (int k = 3; k <= 7; ++k) r.pushBack() = k;
  EXPECT_EQ(r.size(), 3);
  EXPECT_EQ(items(r), (std::vector<int>{5, 6, 7}));
  EXPECT_EQ(r[0], 5);
  EXPECT_EQ(r[2], 7);
  EXPECT_EQ(r.back(), 7);
  EXPECT_EQ(std::count(r.begin(), r.end(), 6), 1);
}

TEST(Ring, ANewItemTakesTheOldestOnesSlotAsItWas) {
  Ring<std::vector<int>> r(2);
  r.pushBack().assign(100, 1);
  r.pushBack().assign(50, 2);
  std::vector<int>& slot = r.pushBack();  // the first item's slot, its 100 entries still there
  EXPECT_EQ(slot.size(), 100u);
  const int* storage = slot.data();
  slot.assign(80, 3);  // fits: the same storage
  EXPECT_EQ(slot.data(), storage);
  EXPECT_EQ(r[0].front(), 2);
  EXPECT_EQ(r.back().size(), 80u);
  EXPECT_EQ(r.size(), 2);
}

TEST(Ring, OfOneKeepsTheNewest) {
  Ring<int> r(1);
  r.pushBack() = 4;
  r.pushBack() = 9;
  EXPECT_EQ(items(r), std::vector<int>{9});
}

}  // namespace
}  // namespace dvs::test
