// A small cart-pole training set whose "oracle" is a smooth function of the warm start and goal
// (shared by the CPU and GPU trainer tests).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

#include "host/io/dataset.hpp"
#include "kernels/tasks/cartpole.hpp"

namespace miso::test {

// Cart-pole instances whose "oracle" is a smooth function of the warm start and goal, so a small
// network can learn it; states are the rollout of those controls.
inline io::Dataset synthetic_cartpole(int n, uint64_t seed) {
  io::Dataset d = io::make_dataset("cartpole", n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> U(-1, 1);
  CartpoleTask::Params p;
  const int H = d.H, NX = d.nx;
  for (int i = 0; i < n; ++i) {
    float* x0 = d.current_state.data() + i * NX;
    for (int j = 0; j < NX; ++j) x0[j] = 0.5f * U(rng);
    const float goal = 2 * U(rng);
    for (int t = 0; t <= H; ++t) {
      d.reference[(static_cast<size_t>(i) * (H + 1) + t) * NX] = goal;
      for (int j = 0; j < NX; ++j) d.warm_start_state_trajectory[(static_cast<size_t>(i) * (H + 1) + t) * NX + j] = x0[j] * (1 - 0.1f * t);
    }
    float* xs = d.state_trajectory.data() + static_cast<size_t>(i) * (H + 1) * NX;
    std::copy(x0, x0 + NX, xs);
    for (int t = 0; t < H; ++t) {
      const float ws = 0.5f * U(rng);
      d.warm_start_input_trajectory[static_cast<size_t>(i) * H + t] = ws;
      const float u = 2.f * (goal - x0[0]) * std::exp(-0.3f * t) + ws;
      d.input_trajectory[static_cast<size_t>(i) * H + t] = u;
      CartpoleTask::step(p, xs + t * NX, &u, xs + (t + 1) * NX, static_cast<float*>(nullptr));
    }
  }
  return d;
}

}  // namespace miso::test
