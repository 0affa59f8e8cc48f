// MPPI for one candidate on the device: a port of miso/solvers/mppi.hpp (the reference; the math
// and the noise mapping are documented there). A sample's score S_k is the CPU's own function
// (kernels/solvers/mppi_score.hpp), and the noise of the weighted sum the same Philox mapping and
// clamp (kernels/solvers/noise.hpp), so CPU and GPU draw the same ε for the same seed. Nothing of size
// samples x H x NU is stored: ε̃ is recomputed from the counter when the weighted sum is formed;
// the sample scores S_k live in `total` (samples doubles per candidate, global memory).
// Two versions: one thread per candidate, and one warp per candidate (lane l takes samples
// l, l+32, ...; min, normalizer and the weighted noise sum are warp reductions). nvcc only.
#pragma once

#include "cuda/solvers/device_common.cuh"
#include "cuda/solvers/device_options.h"
#include "kernels/solvers/mppi_score.hpp"
#include "kernels/solvers/noise.hpp"

namespace miso::cuda::dev {

//! ε̃ of sample k at entry i = t*NU + j (post-clamp noise) for the nominal value ui.
template <class Task, class S>
MISO_DEV S mppi_noise(const MppiOpt& opt, uint32_t problem_id, uint32_t candidate, uint32_t update, int k, int i, S ui,
                      const S* lb, const S* ub, S* v_out) {
  constexpr int NU = Task::NU;
  const int t = i / NU, j = i % NU;
  const double z = contract::mppi_standard_normal<Task>(opt.seed, problem_id, candidate, update, k, t, j);
  const S v = contract::mppi_perturbed<S>(ui, opt.sigma[j], z, lb[j], ub[j]);
  if (v_out) *v_out = v;
  return v - ui;
}

//! One thread: mppi_solve. total: (samples) scratch.
template <class Task, class S>
MISO_DEV int mppi_solve(const typename Task::Params& p, const MppiOpt& opt, const Deadline& deadline, uint32_t problem_id,
                        uint32_t candidate, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost, double* total) {
  constexpr int NU = Task::NU, H = Task::H;
  const int K = opt.samples;
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);
  const double stage0_zero = contract::mppi_stage0_zero<Task, S>(p, x0, ref);
  int done = 0;
  for (int it = 0; it < opt.updates; ++it) {
    const uint32_t up = static_cast<uint32_t>(it);
    for (int k = 0; k < K; ++k)
      total[k] = contract::mppi_sample_score<Task, S>(p, opt.seed, opt.lambda, opt.sigma, opt.inv_var, problem_id, candidate, up, k,
                                                      x0, ref, u, lb, ub, stage0_zero, static_cast<S*>(nullptr));
    bool any_finite = false;
    double beta = 0;
    for (int k = 0; k < K; ++k)
      if (km::isfinite(total[k]) && (!any_finite || total[k] < beta)) { beta = total[k]; any_finite = true; }
    if (any_finite) {
      const double factor = 1.0 / opt.lambda;
      double eta = 0;
      for (int k = 0; k < K; ++k) eta += km::isfinite(total[k]) ? km::exp(-factor * (total[k] - beta)) : 0.0;
      const double inv_eta = 1.0 / eta;
      double du[H * NU];
      for (int i = 0; i < H * NU; ++i) du[i] = 0;
      for (int k = 0; k < K; ++k) {
        const double w = (km::isfinite(total[k]) ? km::exp(-factor * (total[k] - beta)) : 0.0) * inv_eta;
        for (int i = 0; i < H * NU; ++i)
          du[i] += w * static_cast<double>(mppi_noise<Task, S>(opt, problem_id, candidate, up, k, i, u[i], lb, ub, nullptr));
      }
      for (int i = 0; i < H * NU; ++i) u[i] = S(static_cast<double>(u[i]) + du[i]);
    }
    ++done;
    if (deadline.passed()) break;
  }
  S u_applied[H * NU];
  *cost = rollout<Task, S>(p, x0, ref, u, u_applied, x);
  return done;
}

MISO_DEV double warp_min(double v) {
#pragma unroll
  for (int o = 16; o > 0; o >>= 1) v = fmin(v, __shfl_xor_sync(0xffffffffu, v, o));
  return v;
}
MISO_DEV double warp_sum(double v) {
#pragma unroll
  for (int o = 16; o > 0; o >>= 1) v += __shfl_xor_sync(0xffffffffu, v, o);
  return v;
}

//! One warp (all 32 lanes call this with the same arguments): every lane ends with the same u;
//! lane 0's x/cost are the result (all lanes compute them). total: (samples) scratch; lane l
//! writes and reads only its own entries, so no barrier is needed.
template <class Task, class S>
MISO_DEV int mppi_solve_warp(const typename Task::Params& p, const MppiOpt& opt, const Deadline& deadline,
                             uint32_t problem_id, uint32_t candidate, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost,
                             double* total, int lane) {
  constexpr int NU = Task::NU, H = Task::H;
  const int K = opt.samples;
  const double inf = __longlong_as_double(0x7ff0000000000000LL);
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);
  const double stage0_zero = contract::mppi_stage0_zero<Task, S>(p, x0, ref);
  int done = 0;
  for (int it = 0; it < opt.updates; ++it) {
    const uint32_t up = static_cast<uint32_t>(it);
    double my_min = inf;
    for (int k = lane; k < K; k += 32) {
      total[k] = contract::mppi_sample_score<Task, S>(p, opt.seed, opt.lambda, opt.sigma, opt.inv_var, problem_id, candidate, up, k,
                                                      x0, ref, u, lb, ub, stage0_zero, static_cast<S*>(nullptr));
      if (km::isfinite(total[k])) my_min = fmin(my_min, total[k]);
    }
    const double beta = warp_min(my_min);
    if (beta < inf) {  // some sample is finite
      const double factor = 1.0 / opt.lambda;
      double my_eta = 0;
      for (int k = lane; k < K; k += 32) my_eta += km::isfinite(total[k]) ? km::exp(-factor * (total[k] - beta)) : 0.0;
      const double inv_eta = 1.0 / warp_sum(my_eta);
      double du[H * NU];
      for (int i = 0; i < H * NU; ++i) du[i] = 0;
      for (int k = lane; k < K; k += 32) {
        const double w = (km::isfinite(total[k]) ? km::exp(-factor * (total[k] - beta)) : 0.0) * inv_eta;
        for (int i = 0; i < H * NU; ++i)
          du[i] += w * static_cast<double>(mppi_noise<Task, S>(opt, problem_id, candidate, up, k, i, u[i], lb, ub, nullptr));
      }
      for (int i = 0; i < H * NU; ++i) u[i] = S(static_cast<double>(u[i]) + warp_sum(du[i]));
    }
    ++done;
    // Every lane must take the same branch: lane 0 reads the clock for the warp.
    const int stop = __shfl_sync(0xffffffffu, deadline.passed() ? 1 : 0, 0);
    if (stop) break;
  }
  S u_applied[H * NU];
  *cost = rollout<Task, S>(p, x0, ref, u, u_applied, x);
  return done;
}

}  // namespace miso::cuda::dev
