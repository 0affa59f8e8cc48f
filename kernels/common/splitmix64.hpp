// SplitMix64 (Steele, Lea and Flood, OOPSLA'14; Vigna's reference constants), written once for
// every seed-derivation and small reproducible stream in miso: the trainer's shuffle, the driving
// scenario generator's seeds, the evaluation's per-step stream ids, the example task's sampler.
// Datasets, shuffles and evaluation streams depend on these exact bits: do not change them.
#pragma once

#include <stdint.h>

#include "kernels/common/hd.hpp"

namespace miso {

inline constexpr uint64_t kSplitMix64Gamma = 0x9E3779B97F4A7C15ull;  //!< the golden-ratio increment

//! SplitMix64's output function (the finalizer): a bijective 64-bit mix.
MISO_HD constexpr uint64_t splitmix64_mix(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

//! The value form: the first output of a SplitMix64 stream started at x (x + gamma, mixed).
MISO_HD constexpr uint64_t splitmix64(uint64_t x) { return splitmix64_mix(x + kSplitMix64Gamma); }

//! The stream form: advances the state s by gamma and returns the next output.
MISO_HD constexpr uint64_t splitmix64_next(uint64_t& s) {
  s += kSplitMix64Gamma;
  return splitmix64_mix(s);
}

//! A double in [0, 1) from the top 53 bits of a 64-bit output.
MISO_HD constexpr double splitmix64_unit(uint64_t z) { return static_cast<double>(z >> 11) * 0x1.0p-53; }

}  // namespace miso
