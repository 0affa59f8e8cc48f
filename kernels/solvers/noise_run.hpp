// A run of consecutive draws of one Philox stream with one Philox evaluation per counter: normals
// come in pairs per counter (kernels/common/philox.hpp: even n is the first Box-Muller output of
// counter n >> 1, odd n the second), and philox_normal(n) computes both to return one. A sampling
// optimizer that needs every draw n = first .. first + count - 1 (MPPI's row of sample k:
// first = sample_noise_index(k, 0, 0), count = H * NU) gets the same numbers, bit for bit, for half
// the Philox rounds, logarithms and square roots. The CPU (miso/solvers/mppi.hpp) and the GPU
// (cuda/solvers/mppi_block.cuh) both call it.
#pragma once

#include <stdint.h>

#include "kernels/common/hd.hpp"
#include "kernels/common/philox.hpp"

namespace miso::contract {

//! Calls f(i, z) for i = 0 .. count-1 in increasing order, z = philox_normal(seed, a, b, c, first + i).
template <class F>
MISO_HD void philox_normal_run(uint64_t seed, uint32_t a, uint32_t b, uint32_t c, uint32_t first, int count, F&& f) {
  double z0, z1;
  int i = 0;
  if ((first & 1u) && count > 0) {  // the run starts on a counter's second output
    philox_normal2(seed, a, b, c, first >> 1, &z0, &z1);
    f(0, z1);
    i = 1;
  }
  for (; i + 1 < count; i += 2) {
    philox_normal2(seed, a, b, c, (first + static_cast<uint32_t>(i)) >> 1, &z0, &z1);
    f(i, z0);
    f(i + 1, z1);
  }
  if (i < count) {  // the run ends on a counter's first output
    philox_normal2(seed, a, b, c, (first + static_cast<uint32_t>(i)) >> 1, &z0, &z1);
    f(i, z0);
  }
}

}  // namespace miso::contract
