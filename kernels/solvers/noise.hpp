// The sampling optimizers' noise, written once for both backends so that the CPU and the GPU draw
// the same numbers: the Philox index maps of MPPI and CEM (kernels/common/philox.hpp), MPPI's
// default σ, and the clamped perturbation each builds from a draw. miso/solvers/mppi.hpp and
// cem.hpp (the CPU references) and cuda/solvers/mppi.cuh and cem.cuh call these.
//
// Streams: a draw is philox_normal(seed, a = problem_id, b = candidate, c, n) with
// n = (k·H + t)·NU + j for sample k, time t, control j. MPPI puts its update index in c
// (0 <= c < 2^31); CEM puts kCemStreamTag | iteration (c >= 2^31), so the two never share a
// counter, whatever the seeds. A draw depends on these indices only, never on the batch layout,
// the thread or the sample count (the first K samples of a run with more samples are those of a
// run with K).
#pragma once

#include <stdint.h>

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"
#include "kernels/common/philox.hpp"

namespace miso::contract {

//! MPPI's noise std when MppiOptions::noise_sigma is empty: the reference's Σ = 1e-3·I.
inline constexpr double kMppiDefaultSigma = 0.031622776601683791;  // sqrt(1e-3)
//! CEM's initial sampling std when CemOptions::init_std is empty: MPPI's default σ.
inline constexpr double kCemDefaultStd = kMppiDefaultSigma;
//! The high bit of the counter word c marks CEM's streams (MPPI's update index stays below it).
inline constexpr uint32_t kCemStreamTag = 0x80000000u;

//! The position n = (k·H + t)·NU + j of sample k, time t, control j in a stream (must fit 32 bits:
//! samples · H · NU <= 2^32, checked by the options' validation).
template <class Task>
MISO_HD uint32_t sample_noise_index(int k, int t, int j) {
  return (static_cast<uint32_t>(k) * Task::H + static_cast<uint32_t>(t)) * Task::NU + static_cast<uint32_t>(j);
}

//! The standard normal behind MPPI's ε for candidate (problem_id, candidate), update `update`,
//! sample k, time t, control j: Philox4x32-10 with key (seed low word, seed high word) and counter
//! (n >> 1, problem_id, candidate, update); even n take the first Box-Muller output, odd n the second.
template <class Task>
MISO_HD double mppi_standard_normal(uint64_t seed, uint32_t problem_id, uint32_t candidate, uint32_t update, int k, int t,
                                    int j) {
  return philox_normal(seed, problem_id, candidate, update, sample_noise_index<Task>(k, t, j));
}

//! The standard normal behind CEM's sample k of iteration `iteration` at time t, control j: as MPPI's
//! with counter word c = kCemStreamTag | iteration (iteration < 2^31).
template <class Task>
MISO_HD double cem_standard_normal(uint64_t seed, uint32_t problem_id, uint32_t candidate, uint32_t iteration, int k,
                                   int t, int j) {
  return philox_normal(seed, problem_id, candidate, kCemStreamTag | iteration, sample_noise_index<Task>(k, t, j));
}

//! MPPI's perturbed control, torch order max(min(U + ε, u_max), u_min) with ε = S(σ·z) rounded to S once.
template <class S>
MISO_HD S mppi_perturbed(S u, double sigma, double z, S lb, S ub) {
  return km::max_s(km::min_s(S(u + S(sigma * z)), ub), lb);
}

//! CEM's sample of one control: S(mean + std·z) (formed in double, rounded to S once), clamped to
//! [lb, ub] in the same order as MPPI's.
template <class S>
MISO_HD S cem_sample(double mean, double std, double z, S lb, S ub) {
  return km::max_s(km::min_s(S(mean + std * z), ub), lb);
}

//! CEM's elite count: max(1, ceil(elite_fraction · samples)), at most samples; the product is
//! taken 1e-9 down first, so a fraction written in decimal (0.1 · 30) gives the count it means (3).
MISO_HD int cem_elite_count(double elite_fraction, int samples) {
  int n = static_cast<int>(::ceil(elite_fraction * static_cast<double>(samples) - 1e-9));
  if (n < 1) n = 1;
  if (n > samples) n = samples;
  return n;
}

}  // namespace miso::contract
