// CEM for one candidate on the device: a port of miso/solvers/cem.hpp (the reference; the algorithm
// and the result rule are documented there). The samples come from the same Philox map and clamp
// (kernels/solvers/noise.hpp), so CPU and GPU draw the same sequences for the same seed. Nothing of
// size samples x H x NU is stored: a sample is recomputed from its counter when the elite statistics
// or the best sequence need it; the sample costs J_k live in `total` (samples doubles per candidate,
// global memory). Elites are the samples of rank < n_elite, rank_k = #{k' : J_k' < J_k, or J_k' = J_k
// and k' < k}, the reference's stable sort. Two versions: one thread per candidate, and one warp per
// candidate (lane l takes samples l, l+32, ...; the elite sums and the best sample are warp
// reductions: each lane's partial sum, then a butterfly, so the elite mean and variance round differently from
// the reference's sums in sample order, ~1e-16 relative; the thread version sums in the reference's order). nvcc only.
#pragma once

#include "cuda/solvers/device_common.cuh"
#include "cuda/solvers/device_options.h"
#include "cuda/solvers/mppi.cuh"  // warp_min, warp_sum
#include "kernels/solvers/noise.hpp"

namespace miso::cuda::dev {

//! Sample k of iteration it into v (H*NU) from the current mean and std.
template <class Task, class S>
MISO_DEV void cem_draw(const CemOpt& opt, uint32_t problem_id, uint32_t candidate, uint32_t it, int k, const double* mean,
                       const double* sd, const S* lb, const S* ub, S* v) {
  constexpr int NU = Task::NU, H = Task::H;
  for (int t = 0; t < H; ++t)
    for (int j = 0; j < NU; ++j) {
      const int i = t * NU + j;
      const double z = contract::cem_standard_normal<Task>(opt.seed, problem_id, candidate, it, k, t, j);
      v[i] = contract::cem_sample<S>(mean[i], sd[i], z, lb[j], ub[j]);
    }
}

//! J of seq as the reference's J_of: +inf where not finite.
template <class Task, class S>
MISO_DEV double cem_cost(const typename Task::Params& p, const S* x0, const S* ref, const S* seq) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  S ua[H * NU], xs[(H + 1) * NX];
  const double J = static_cast<double>(rollout<Task, S>(p, x0, ref, seq, ua, xs));
  return km::isfinite(J) ? J : __longlong_as_double(0x7ff0000000000000LL);
}

//! Whether sample k is an elite: finite and of rank < n_elite among total[0..K).
MISO_DEV bool cem_is_elite(const double* total, int K, int k, int n_elite) {
  const double Jk = total[k];
  if (!km::isfinite(Jk)) return false;
  int rank = 0;
  for (int q = 0; q < K && rank < n_elite; ++q)
    if (total[q] < Jk || (total[q] == Jk && q < k)) ++rank;
  return rank < n_elite;
}

//! μ, σ <- α μ + (1 − α) m, α σ + (1 − α) sqrt(var) for entry i.
MISO_DEV void cem_refit(const CemOpt& opt, double* mean, double* sd, int i, double m, double var) {
  mean[i] = opt.momentum * mean[i] + (1.0 - opt.momentum) * m;
  sd[i] = opt.momentum * sd[i] + (1.0 - opt.momentum) * ::sqrt(var);
}

//! One thread: cem_solve. total: (samples) scratch.
template <class Task, class S>
MISO_DEV int cem_solve(const typename Task::Params& p, const CemOpt& opt, const Deadline& deadline, uint32_t problem_id,
                       uint32_t candidate, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost, double* total) {
  constexpr int NU = Task::NU, H = Task::H, HU = H * NU;
  const int K = opt.samples;
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);
  double mean[HU], sd[HU], m[HU], var[HU];
  for (int i = 0; i < HU; ++i) { mean[i] = static_cast<double>(u[i]); sd[i] = opt.std0[i % NU]; }
  S best[HU], v[HU];
  for (int i = 0; i < HU; ++i) best[i] = u[i];
  double best_J = cem_cost<Task, S>(p, x0, ref, u);
  int done = 0;
  for (int it = 0; it < opt.iterations; ++it) {
    const uint32_t uit = static_cast<uint32_t>(it);
    for (int k = 0; k < K; ++k) {
      cem_draw<Task, S>(opt, problem_id, candidate, uit, k, mean, sd, lb, ub, v);
      total[k] = cem_cost<Task, S>(p, x0, ref, v);
      if (total[k] < best_J) {
        best_J = total[k];
        for (int i = 0; i < HU; ++i) best[i] = v[i];
      }
    }
    // Elite sums in k order (two passes: mean, then squared deviations), samples recomputed.
    int n_e = 0;
    for (int i = 0; i < HU; ++i) { m[i] = 0; var[i] = 0; }
    for (int k = 0; k < K; ++k)
      if (cem_is_elite(total, K, k, opt.n_elite)) {
        ++n_e;
        cem_draw<Task, S>(opt, problem_id, candidate, uit, k, mean, sd, lb, ub, v);
        for (int i = 0; i < HU; ++i) m[i] += static_cast<double>(v[i]);
      }
    if (n_e > 0) {
      for (int i = 0; i < HU; ++i) m[i] /= n_e;
      for (int k = 0; k < K; ++k)
        if (cem_is_elite(total, K, k, opt.n_elite)) {
          cem_draw<Task, S>(opt, problem_id, candidate, uit, k, mean, sd, lb, ub, v);
          for (int i = 0; i < HU; ++i) {
            const double d = static_cast<double>(v[i]) - m[i];
            var[i] += d * d;
          }
        }
      for (int i = 0; i < HU; ++i) cem_refit(opt, mean, sd, i, m[i], var[i] / n_e);
    }
    ++done;
    if (deadline.passed()) break;
  }
  for (int i = 0; i < HU; ++i) v[i] = S(mean[i]);
  if (cem_cost<Task, S>(p, x0, ref, v) < best_J)
    for (int i = 0; i < HU; ++i) best[i] = v[i];
  for (int i = 0; i < HU; ++i) u[i] = best[i];
  S u_applied[HU];
  *cost = rollout<Task, S>(p, x0, ref, u, u_applied, x);
  return done;
}

MISO_DEV int warp_min_int(int v) {
#pragma unroll
  for (int o = 16; o > 0; o >>= 1) v = min(v, __shfl_xor_sync(0xffffffffu, v, o));
  return v;
}

//! One warp (all 32 lanes call this with the same arguments): every lane ends with the same u, mean
//! and std; lane 0's x/cost are the result (all lanes compute them). total: (samples) scratch, lane l
//! writes entries l, l+32, ... and, after a __syncwarp, every lane reads all of them for the ranks.
//! The best sample of an iteration is the warp's lowest (J, k); its lanes then all redraw it.
template <class Task, class S>
MISO_DEV int cem_solve_warp(const typename Task::Params& p, const CemOpt& opt, const Deadline& deadline,
                            uint32_t problem_id, uint32_t candidate, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost,
                            double* total, int lane) {
  constexpr int NU = Task::NU, H = Task::H, HU = H * NU;
  const int K = opt.samples;
  const double inf = __longlong_as_double(0x7ff0000000000000LL);
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);
  double mean[HU], sd[HU], m[HU], var[HU];
  for (int i = 0; i < HU; ++i) { mean[i] = static_cast<double>(u[i]); sd[i] = opt.std0[i % NU]; }
  S best[HU], v[HU];
  for (int i = 0; i < HU; ++i) best[i] = u[i];
  double best_J = cem_cost<Task, S>(p, x0, ref, u);
  int done = 0;
  for (int it = 0; it < opt.iterations; ++it) {
    const uint32_t uit = static_cast<uint32_t>(it);
    double my_J = inf;
    int my_k = 0x7fffffff;
    for (int k = lane; k < K; k += 32) {
      cem_draw<Task, S>(opt, problem_id, candidate, uit, k, mean, sd, lb, ub, v);
      total[k] = cem_cost<Task, S>(p, x0, ref, v);
      if (total[k] < my_J) { my_J = total[k]; my_k = k; }  // k rises: ties keep the lower k
    }
    __syncwarp();
    // The iteration's best (J, k), ties to the lower k; it replaces the best so far when strictly lower.
    const double it_J = warp_min(my_J);
    const int it_k = warp_min_int(my_J == it_J ? my_k : 0x7fffffff);
    if (it_J < best_J) {
      best_J = it_J;
      cem_draw<Task, S>(opt, problem_id, candidate, uit, it_k, mean, sd, lb, ub, best);
    }
    int my_n = 0;
    for (int i = 0; i < HU; ++i) { m[i] = 0; var[i] = 0; }
    for (int k = lane; k < K; k += 32)
      if (cem_is_elite(total, K, k, opt.n_elite)) {
        ++my_n;
        cem_draw<Task, S>(opt, problem_id, candidate, uit, k, mean, sd, lb, ub, v);
        for (int i = 0; i < HU; ++i) m[i] += static_cast<double>(v[i]);
      }
    const int n_e = static_cast<int>(warp_sum(static_cast<double>(my_n)));
    if (n_e > 0) {
      for (int i = 0; i < HU; ++i) m[i] = warp_sum(m[i]) / n_e;
      for (int k = lane; k < K; k += 32)
        if (cem_is_elite(total, K, k, opt.n_elite)) {
          cem_draw<Task, S>(opt, problem_id, candidate, uit, k, mean, sd, lb, ub, v);
          for (int i = 0; i < HU; ++i) {
            const double d = static_cast<double>(v[i]) - m[i];
            var[i] += d * d;
          }
        }
      for (int i = 0; i < HU; ++i) cem_refit(opt, mean, sd, i, m[i], warp_sum(var[i]) / n_e);
    }
    __syncwarp();  // every lane has read total before the next iteration overwrites it
    ++done;
    const int stop = __shfl_sync(0xffffffffu, deadline.passed() ? 1 : 0, 0);  // lane 0 reads the clock for the warp
    if (stop) break;
  }
  for (int i = 0; i < HU; ++i) v[i] = S(mean[i]);
  if (cem_cost<Task, S>(p, x0, ref, v) < best_J)
    for (int i = 0; i < HU; ++i) best[i] = v[i];
  for (int i = 0; i < HU; ++i) u[i] = best[i];
  S u_applied[HU];
  *cost = rollout<Task, S>(p, x0, ref, u, u_applied, x);
  return done;
}

}  // namespace miso::cuda::dev
