// Counter-based RNG shared by the CPU and GPU backends: Philox4x32-10 (Salmon et al., SC'11).
// A draw is a pure function of (key, counter), so the host loop and a CUDA thread that compute the
// same (seed, problem, candidate, sample, step) get the same number, whatever the scheduling.
#pragma once

#include <stdint.h>

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"

namespace miso {

struct PhiloxCounter { uint32_t c[4]; };
struct PhiloxKey { uint32_t k[2]; };

MISO_HD void philox_mulhilo(uint32_t a, uint32_t b, uint32_t* hi, uint32_t* lo) {
  const uint64_t p = static_cast<uint64_t>(a) * static_cast<uint64_t>(b);
  *hi = static_cast<uint32_t>(p >> 32);
  *lo = static_cast<uint32_t>(p);
}

//! Philox4x32 with 10 rounds: four independent 32-bit words per (key, counter).
MISO_HD PhiloxCounter philox4x32_10(PhiloxCounter ctr, PhiloxKey key) {
  const uint32_t M0 = 0xD2511F53u, M1 = 0xCD9E8D57u, W0 = 0x9E3779B9u, W1 = 0xBB67AE85u;
  for (int round = 0; round < 10; ++round) {
    uint32_t hi0, lo0, hi1, lo1;
    philox_mulhilo(M0, ctr.c[0], &hi0, &lo0);
    philox_mulhilo(M1, ctr.c[2], &hi1, &lo1);
    PhiloxCounter next;
    next.c[0] = hi1 ^ ctr.c[1] ^ key.k[0];
    next.c[1] = lo1;
    next.c[2] = hi0 ^ ctr.c[3] ^ key.k[1];
    next.c[3] = lo0;
    ctr = next;
    key.k[0] += W0;
    key.k[1] += W1;
  }
  return ctr;
}

//! Uniform in (0, 1] from 32 random bits (never 0, so log() in Box-Muller is finite).
MISO_HD double philox_uniform_open0(uint32_t bits) { return (static_cast<double>(bits) + 1.0) * (1.0 / 4294967296.0); }

//! Two independent standard normals (Box-Muller in double) for the stream (seed; a, b, c) at
//! position `index`. The four counter words are (index, a, b, c); the key is the 64-bit seed.
MISO_HD void philox_normal2(uint64_t seed, uint32_t a, uint32_t b, uint32_t c, uint32_t index, double* z0, double* z1) {
  PhiloxCounter ctr{{index, a, b, c}};
  PhiloxKey key{{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)}};
  const PhiloxCounter r = philox4x32_10(ctr, key);
  const double u1 = philox_uniform_open0(r.c[0]);
  const double u2 = (static_cast<double>(r.c[1]) + 0.5) * (1.0 / 4294967296.0);
  const double rad = ::sqrt(-2.0 * ::log(u1));
  const double ang = 2.0 * km::kPi * u2;
  *z0 = rad * ::cos(ang);
  *z1 = rad * ::sin(ang);
}

//! The n-th standard normal of stream (seed; a, b, c): normals come in pairs per counter.
MISO_HD double philox_normal(uint64_t seed, uint32_t a, uint32_t b, uint32_t c, uint32_t n) {
  double z0, z1;
  philox_normal2(seed, a, b, c, n >> 1, &z0, &z1);
  return (n & 1u) ? z1 : z0;
}

}  // namespace miso
