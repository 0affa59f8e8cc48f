// What data-parallel training relies on in host/nn: the dropout masks of a slice of a batch (a rank's
// part) are exactly that slice of the whole batch's masks, at any offset, also unaligned to Philox's 4.
#include <gtest/gtest.h>

#include <vector>

#include "host/nn/layers.hpp"

namespace miso::nn {
namespace {

TEST(DropoutSlice, EqualsTheWholeMasksSlice) {
  const int64_t n = 1003;
  std::vector<float> whole(n);
  dropout_mask(whole.data(), n, 0.3, 77, 5, 2);
  for (int64_t first : {0, 1, 3, 4, 250, 1001}) {
    for (int64_t len : {1, 2, 7, 64}) {
      if (first + len > n) continue;
      std::vector<float> part(len);
      dropout_mask(part.data(), len, 0.3, 77, 5, 2, first);
      EXPECT_EQ(part, std::vector<float>(whole.begin() + first, whole.begin() + first + len)) << first << " + " << len;
    }
  }
  int dropped = 0;
  for (float m : whole) dropped += m == 0.f;
  EXPECT_GT(dropped, 200);  // p = 0.3 of 1003: the masks are not trivially all ones
  EXPECT_LT(dropped, 400);
}

}  // namespace
}  // namespace miso::nn
