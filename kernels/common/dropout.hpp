// Inverted-dropout multipliers shared by the CPU trainer (host/nn/layers.cpp) and the GPU one
// (cuda/nn/train_layers.cu), so both draw the same masks from the same Philox counters.
#pragma once

#include <stdint.h>

#include "kernels/common/hd.hpp"
#include "kernels/common/philox.hpp"

namespace miso {

//! Elements 4j .. 4j+3 of dropout stream (key, stream, site): 0 with probability p, else keep
//! (= 1 / (1 - p)).
template <class S>
MISO_HD void dropout_counter(const PhiloxKey& key, uint32_t stream, uint32_t site, int64_t j, double p, S keep, S out[4]) {
  const PhiloxCounter ctr{{static_cast<uint32_t>(j), static_cast<uint32_t>(static_cast<uint64_t>(j) >> 32), stream, site}};
  const PhiloxCounter r = philox4x32_10(ctr, key);
  for (int q = 0; q < 4; ++q) {
    const double u = (static_cast<double>(r.c[q]) + 0.5) * (1.0 / 4294967296.0);
    out[q] = u < p ? S(0) : keep;
  }
}

}  // namespace miso
