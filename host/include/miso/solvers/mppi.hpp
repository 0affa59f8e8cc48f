// MPPI for one candidate on the CPU: pytorch_mppi's update as the paper vendors it (spec/reference.md
// §7.2), header-only over the task concept (kernels/tasks/task_concept.hpp). This is the reference
// the CUDA MPPI is tested against: both score a sample with kernels/solvers/mppi_score.hpp (the same
// function: Philox noise, clamp, rollout) and sum the sample costs and weights in double.
//
// Threads: the samples of one update are independent, so a large update (samples x H at least
// kMppiParallelMinSampleSteps) shares its sample loop, in chunks of samples, with miso::parallel_chunks
// (miso/parallel.hpp: the calling thread works too and no team barrier waits on a descheduled
// thread). Each sample writes only its own S_k and noise row; β, η, the weights and U's update stay
// serial in sample order, so the result is bit for bit the same for every thread count. Nested in
// the batch driver's loop over candidates (solve_task.hpp: a pool item, or an OpenMP region) the
// loop stays on its thread: parallel_chunks runs it serially there.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "miso/solvers/common.hpp"
#include "kernels/common/math.hpp"
#include "kernels/common/philox.hpp"
#include "kernels/solvers/noise.hpp"
#include "kernels/solvers/mppi_score.hpp"
#include "miso/error.hpp"
#include "miso/options.hpp"
#include "miso/parallel.hpp"

namespace miso::host {

//! Noise std used when MppiOptions::noise_sigma is empty: the reference's Σ = 1e-3·I
//! (kernels/solvers/noise.hpp, which the GPU reads too).
inline constexpr double kMppiDefaultSigma = ::miso::contract::kMppiDefaultSigma;

//! The standard normal behind ε of candidate (problem_id, candidate) at MPPI update `update`,
//! sample k, time t, control dimension j: philox_normal(seed, problem_id, candidate, update,
//! n = (k·H + t)·NU + j). The mapping is defined once, for both backends, in kernels/solvers/noise.hpp.
using ::miso::contract::mppi_standard_normal;

//! Per-control noise std σ_j (opt.noise_sigma, or kMppiDefaultSigma for every control when empty).
template <class Task>
inline void mppi_noise_sigma(const miso::MppiOptions& opt, double* sigma /*(NU)*/) {
  for (int j = 0; j < Task::NU; ++j) sigma[j] = opt.noise_sigma.empty() ? kMppiDefaultSigma : opt.noise_sigma[j];
}

//! Samples x horizon from which one update shares its sample loop. Measured on the 2-core CI VM,
//! idle (2026-12-18; one mppi_solve update in float, median of 5, 1 thread vs 2, cart-pole H = 9,
//! reacher H = 10, MPPI-Generic's cart-pole H = 100; 46-136 ns per sample-step): with the pool's
//! worker polling (updates back to back) 2 threads break even at 70-200 sample-steps and are 1.6-1.8x
//! faster at ~1000; a sleeping worker takes 10-60 us to wake (miso/parallel.hpp), which the same
//! sweep on OpenMP threads with OMP_WAIT_POLICY=passive put at a break-even of 300-800 sample-steps
//! (30-45 us of work). 1024 sample-steps (47-140 us) is above both.
inline constexpr long long kMppiParallelMinSampleSteps = 1024;

//! Whether one update of `samples` x `horizon` shares its sample loop: at least
//! kMppiParallelMinSampleSteps (below, waking a second thread costs more than it saves).
//! parallel_chunks then keeps it on the calling thread where it cannot or should not share: one
//! thread configured (OMP_NUM_THREADS, omp_set_num_threads), a nested call (inside a pool item or an
//! active OpenMP region), the pool held by another loop, or the pool pausing after sharing lost.
inline bool mppi_shares_samples(int samples, int horizon) {
  return static_cast<long long>(samples) * horizon >= kMppiParallelMinSampleSteps;
}

//! One candidate. u: (H,NU) nominal sequence in, updated sequence out; x: ((H+1),NX) out = the
//! rollout of the returned u from x0; *cost: its J (Σ stage + terminal, as host::rollout). Returns
//! the number of updates run (opt.updates, or fewer when ctx.deadline passes; always >= 1).
//!
//! Each update, for samples k = 0..K-1 (K = opt.samples):
//!   ε_{k,t,j} = S(σ_j · z), z = mppi_standard_normal(...)     (rounded to S once)
//!   v_k = clamp(U + ε_k, control_bounds),  ε̃_k = v_k − U     (post-clamp noise, as pytorch_mppi)
//!   S_k = R(v_k) + λ Σ_t Σ_j U_{t,j} ε̃_{k,t,j} / σ_j²         (λ U_tᵀ Σ⁻¹ ε̃_t; a σ_j = 0 term is 0)
//!   β = min_k S_k,  w_k = exp(−(1/λ)(S_k − β)) / Σ_i exp(−(1/λ)(S_i − β)),  U ← U + Σ_k w_k ε̃_k.
//! Updates repeat from the new U with no shift (the reference's command(shift_nominal_trajectory=False)).
//!
//! Rollout cost R: the reference (reacher) sums c(s_t) over the states after each control,
//! t = 1..H, i.e. J without the stage-0 term, which no sample can change. For a general task
//!   R(v) = J(v) − ℓ_0(x_0, 0) = [ℓ_0(x_0, v_0) − ℓ_0(x_0, 0)] + Σ_{t=1}^{H−1} ℓ_t(x_t, v_t) + φ(x_H),
//! evaluated on the applied controls like J. ℓ_0(x_0, 0) does not depend on the sample, so the
//! weights are softmax(−J/λ) in exact arithmetic; for state-only costs (reacher, toy) the bracket is
//! exactly 0.0 and R is bit for bit the reference's Σ_{t=1}^{H} c(s_t); for separable costs
//! ℓ_t = q(x_t) + r(u_t) with φ = q (cart-pole, driving) R = Σ_{t=1}^{H} q(x_t) + Σ_{t<H} r(v_t),
//! the sum pytorch_mppi forms from running_cost(s_{t+1}, u_t) = q + r. R and S_k are summed in
//! double for any S; a sample whose S_k is not finite gets weight 0,
//! and an update where no sample is finite leaves U unchanged (the reference would return NaN).
template <class Task, class S>
int mppi_solve(const typename Task::Params& p, const miso::MppiOptions& opt, const CandidateContext& ctx,
               const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost) {
  constexpr int NU = Task::NU, H = Task::H;
  const int K = opt.samples;
  miso::validate(opt, NU, H);  // also: n = (k·H + t)·NU + j fits the 32-bit Philox counter word

  double sigma[NU], inv_var[NU];
  mppi_noise_sigma<Task>(opt, sigma);
  for (int j = 0; j < NU; ++j) inv_var[j] = sigma[j] > 0 ? 1.0 / (sigma[j] * sigma[j]) : 0.0;
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);

  // ℓ_0(x_0, 0): the constant removed from every sample's J (see above).
  const double stage0_zero = ::miso::contract::mppi_stage0_zero<Task, S>(p, x0, ref);

  std::vector<S> noise(static_cast<size_t>(K) * H * NU);  // ε̃ (K,H,NU), post-clamp
  std::vector<double> total(K), weight(K);                 // S_k and w_k

  // Samples per chunk: about 64 sample-steps (a few microseconds), so claiming a chunk costs little
  // (an atomic increment), a thread slowed by a busy core or woken late claims fewer of them, and a
  // loop just above the threshold still splits into many chunks.
  const int chunk = std::max(1, 64 / H);
  const int64_t chunks = (K + chunk - 1) / chunk;
  const bool share = mppi_shares_samples(K, H);
  int done = 0;
  for (int it = 0; it < opt.updates; ++it) {
    const auto update = static_cast<std::uint32_t>(it);
    auto samples = [&](int64_t c) {  // chunk c: samples [c·chunk, min(K, (c+1)·chunk))
      const int k1 = static_cast<int>(std::min<int64_t>(K, (c + 1) * chunk));
      for (int k = static_cast<int>(c * chunk); k < k1; ++k)
        total[k] = ::miso::contract::mppi_sample_score<Task, S>(p, opt.seed, opt.lambda, sigma, inv_var, ctx.problem_id,
                                                                ctx.candidate, update, k, x0, ref, u, lb, ub, stage0_zero,
                                                                noise.data() + static_cast<size_t>(k) * H * NU);
    };
    if (share) {
      parallel_chunks(chunks, samples);
    } else {
      for (int64_t c = 0; c < chunks; ++c) samples(c);
    }

    bool any_finite = false;
    double beta = 0;
    for (int k = 0; k < K; ++k)
      if (km::isfinite(total[k]) && (!any_finite || total[k] < beta)) { beta = total[k]; any_finite = true; }
    if (any_finite) {
      const double factor = 1.0 / opt.lambda;
      double eta = 0;
      for (int k = 0; k < K; ++k) {
        weight[k] = km::isfinite(total[k]) ? km::exp(-factor * (total[k] - beta)) : 0.0;
        eta += weight[k];
      }
      const double inv_eta = 1.0 / eta;  // eta >= 1: the best sample contributes exp(0)
      for (int k = 0; k < K; ++k) weight[k] *= inv_eta;
      // du_i = Σ_k w_k ε̃_{k,i}, each sum in sample order; k outer reads the noise rows in memory order.
      double du[H * NU] = {};
      for (int k = 0; k < K; ++k) {
        const S* e = noise.data() + static_cast<size_t>(k) * H * NU;
        for (int i = 0; i < H * NU; ++i) du[i] += weight[k] * static_cast<double>(e[i]);
      }
      for (int i = 0; i < H * NU; ++i) u[i] = S(static_cast<double>(u[i]) + du[i]);
    }
    ++done;
    if (ctx.deadline.passed()) break;
  }

  S u_applied[H * NU];
  *cost = rollout<Task, S>(p, x0, ref, u, u_applied, x);
  return done;
}

}  // namespace miso::host
