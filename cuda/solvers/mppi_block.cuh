// MPPI for one candidate on one thread block (kMppiBlockThreads threads, cuda/solvers/mppi_block.h):
// the samples spread over the block, for MPPI as sampling-MPC users run it (256 to 16 384 samples,
// horizons of 100 and more), where a warp per candidate (cuda/solvers/mppi.cuh) leaves the GPU idle
// at small B x K. The algorithm is the CPU reference's (miso/solvers/mppi.hpp, documented there):
// the same Philox draws (kernels/solvers/noise.hpp, drawn in runs by kernels/solvers/noise_run.hpp),
// S_k by the CPU's own function (kernels/solvers/mppi_score.hpp), the same β, η, weights and update. What differs is only
// the order of the block-wide sums (η and Σ_k w_k ε̃_k: per thread, then a warp butterfly, then the
// warps in order), so results equal the CPU's to rounding, and are the same from run to run.
//
// Per update: thread tid scores samples tid, tid + 256, ... (rollout with the noise streamed, nothing
// of size H stored per thread) into `total`; β = block min; each thread turns its S_k into w_k in
// place and η = block sum; then for each pair of entries (i, i + 1) of U every thread sums w_k ε̃_k
// over its samples (ε̃ recomputed from the counter, skipped where w_k = 0, which adds exactly 0),
// the warps reduce, and the warp partials are summed into U. nvcc only.
#pragma once

#include "cuda/solvers/device_common.cuh"
#include "cuda/solvers/device_options.h"
#include "cuda/solvers/mppi.cuh"  // warp_min, warp_sum
#include "cuda/solvers/mppi_block.h"
#include "kernels/solvers/noise.hpp"
#include "kernels/solvers/mppi_score.hpp"

namespace miso::cuda::dev {

//! ε̃ of sample k at entries i0 and i0 + 1 of U (e1 = 0 past the end), as doubles: one Philox call
//! where the two draws share a counter, two where they straddle one.
template <class Task, class S>
MISO_DEV void mppi_noise_pair(const MppiOpt& opt, uint32_t problem_id, uint32_t candidate, uint32_t update, int k,
                              int i0, const S* u, const S* lb, const S* ub, double* e0, double* e1) {
  constexpr int NU = Task::NU, HNU = Task::H * Task::NU;
  const uint32_t n = contract::sample_noise_index<Task>(k, 0, 0) + static_cast<uint32_t>(i0);
  const bool second = i0 + 1 < HNU;
  double za, zb, z0, z1 = 0;
  philox_normal2(opt.seed, problem_id, candidate, update, n >> 1, &za, &zb);
  if (!(n & 1u)) {
    z0 = za;
    z1 = zb;
  } else {
    z0 = zb;
    if (second) philox_normal2(opt.seed, problem_id, candidate, update, (n + 1) >> 1, &z1, &zb);
  }
  const int j0 = i0 % NU;
  *e0 = static_cast<double>(contract::mppi_perturbed<S>(u[i0], opt.sigma[j0], z0, lb[j0], ub[j0]) - u[i0]);
  *e1 = 0;
  if (second) {
    const int j1 = (i0 + 1) % NU;
    *e1 = static_cast<double>(contract::mppi_perturbed<S>(u[i0 + 1], opt.sigma[j1], z1, lb[j1], ub[j1]) - u[i0 + 1]);
  }
}

//! Block-wide min / sum of one double per thread: every thread gets the result. red: kMppiBlockWarps
//! shared slots, free again on return (the second barrier).
MISO_DEV double block_min(double v, double* red) {
  v = warp_min(v);
  if ((threadIdx.x & 31) == 0) red[threadIdx.x >> 5] = v;
  __syncthreads();
  double r = red[0];
  for (int w = 1; w < kMppiBlockWarps; ++w) r = fmin(r, red[w]);
  __syncthreads();
  return r;
}
MISO_DEV double block_sum(double v, double* red) {
  v = warp_sum(v);
  if ((threadIdx.x & 31) == 0) red[threadIdx.x >> 5] = v;
  __syncthreads();
  double r = red[0];
  for (int w = 1; w < kMppiBlockWarps; ++w) r += red[w];
  __syncthreads();
  return r;
}

//! The whole block (blockDim.x == kMppiBlockThreads) calls this with the same arguments. u (H,NU)
//! and x ((H+1),NX) are in shared memory: u in, the updated sequence out; thread 0 writes x (the
//! rollout of u) and *cost. total: (samples) global scratch; red: kMppiBlockWarps doubles and part:
//! kMppiBlockWarps x H x NU doubles of shared memory; stop: one shared int. Returns the updates run.
template <class Task, class S>
MISO_DEV int mppi_solve_block(const typename Task::Params& p, const MppiOpt& opt, const Deadline& deadline,
                              uint32_t problem_id, uint32_t candidate, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/,
                              S* u /*(H,NU) shared*/, S* x /*((H+1),NX) shared*/, S* cost, double* total,
                              double* red, double* part, int* stop) {
  constexpr int NU = Task::NU, H = Task::H, HNU = H * NU;
  const int K = opt.samples, tid = threadIdx.x, lane = tid & 31, warp = tid >> 5;
  const double inf = __longlong_as_double(0x7ff0000000000000LL);
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);
  const double stage0_zero = contract::mppi_stage0_zero<Task, S>(p, x0, ref);
  int done = 0;
  for (int it = 0; it < opt.updates; ++it) {
    const uint32_t up = static_cast<uint32_t>(it);
    double my_min = inf;
    for (int k = tid; k < K; k += kMppiBlockThreads) {
      total[k] = contract::mppi_sample_score<Task, S>(p, opt.seed, opt.lambda, opt.sigma, opt.inv_var, problem_id, candidate, up, k,
                                                      x0, ref, u, lb, ub, stage0_zero, static_cast<S*>(nullptr));
      if (km::isfinite(total[k])) my_min = fmin(my_min, total[k]);
    }
    // total[k] is written and read back by the same thread only: no barrier is needed for it.
    const double beta = block_min(my_min, red);
    if (beta < inf) {  // some sample is finite (the same branch on every thread)
      const double factor = 1.0 / opt.lambda;
      double my_eta = 0;
      for (int k = tid; k < K; k += kMppiBlockThreads) {
        const double w = km::isfinite(total[k]) ? km::exp(-factor * (total[k] - beta)) : 0.0;
        total[k] = w;  // S_k -> unnormalized w_k, in place (each thread reads back only its own samples)
        my_eta += w;
      }
      const double inv_eta = 1.0 / block_sum(my_eta, red);  // η >= 1: the best sample contributes exp(0)
      for (int i0 = 0; i0 < HNU; i0 += 2) {
        double a0 = 0, a1 = 0;
        for (int k = tid; k < K; k += kMppiBlockThreads) {
          const double w = total[k] * inv_eta;
          if (w == 0) continue;  // w_k ε̃ = 0 exactly: no need to draw it
          double e0, e1;
          mppi_noise_pair<Task, S>(opt, problem_id, candidate, up, k, i0, u, lb, ub, &e0, &e1);
          a0 += w * e0;
          a1 += w * e1;
        }
        a0 = warp_sum(a0);
        a1 = warp_sum(a1);
        if (lane == 0) {
          part[warp * HNU + i0] = a0;
          if (i0 + 1 < HNU) part[warp * HNU + i0 + 1] = a1;
        }
      }
      __syncthreads();  // every warp's partials written, and no thread reads u any more this update
      for (int i = tid; i < HNU; i += kMppiBlockThreads) {
        double du = 0;
        for (int w = 0; w < kMppiBlockWarps; ++w) du += part[w * HNU + i];
        u[i] = S(static_cast<double>(u[i]) + du);
      }
      __syncthreads();  // the new U before the next update's samples read it
    }
    ++done;
    // Every thread must take the same branch: thread 0 reads the clock for the block.
    if (tid == 0) *stop = deadline.passed() ? 1 : 0;
    __syncthreads();
    const int s = *stop;
    __syncthreads();  // all have read *stop before thread 0 may write it again
    if (s) break;
  }
  if (tid == 0) {
    S u_applied[HNU];
    *cost = rollout<Task, S>(p, x0, ref, u, u_applied, x);
  }
  return done;
}

}  // namespace miso::cuda::dev
