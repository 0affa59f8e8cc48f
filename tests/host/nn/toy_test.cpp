// The illustrative example (reference.md §10): winner-takes-all predicts both modes for seeds 0-4.
#include "host/nn/toy.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace miso::nn {
namespace {

TEST(Toy, DatasetHoldsTheTwoOptima) {
  const io::Dataset d = toy_dataset();
  EXPECT_EQ(d.n, 2);
  EXPECT_FLOAT_EQ(d.state_trajectory[5], -1.5f);
  EXPECT_FLOAT_EQ(d.state_trajectory[11], 2.f);
}

class ToyWta : public ::testing::TestWithParam<int> {};
TEST_P(ToyWta, PredictsBothModes) {
  const ToyRun r = train_toy("wta", static_cast<uint64_t>(GetParam()));
  ASSERT_EQ(r.final_states.size(), 2u);
  const double lo = std::min(r.final_states[0], r.final_states[1]), hi = std::max(r.final_states[0], r.final_states[1]);
  std::printf("[toy wta seed %d] x_H = %.4f, %.4f\n", GetParam(), lo, hi);
  EXPECT_NEAR(lo, -1.5, 0.15);
  EXPECT_NEAR(hi, 2.0, 0.15);
}
INSTANTIATE_TEST_SUITE_P(Seeds, ToyWta, ::testing::Values(0, 1, 2, 3, 4));

TEST(Toy, EnsembleAveragesTheModes) {
  const ToyRun r = train_toy("ensemble", 0);
  ASSERT_EQ(r.final_states.size(), 2u);
  std::printf("[toy ensemble seed 0] x_H = %.4f, %.4f\n", r.final_states[0], r.final_states[1]);
  for (double x : r.final_states) EXPECT_LT(std::fabs(x), 0.75);  // between the modes, near 0
}

}  // namespace
}  // namespace miso::nn
