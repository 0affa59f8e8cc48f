// MPPI's sample score, written once for both backends: the CPU solver (miso/solvers/mppi.hpp, which
// writes the update's math out) and the GPU kernels (cuda/solvers/mppi.cuh one thread per candidate,
// cuda/solvers/mppi_block.cuh a block per candidate) call these very functions, so that a sample's
// S_k is the same on both, bit for bit, from the same Philox numbers.
#pragma once

#include <stdint.h>

#include "kernels/common/hd.hpp"
#include "kernels/solvers/noise.hpp"
#include "kernels/solvers/noise_run.hpp"

namespace miso::contract {

//! ℓ_0(x_0, 0): the stage-0 cost of zero controls, which no sample can change (R subtracts it).
template <class Task, class S>
MISO_HD double mppi_stage0_zero(const typename Task::Params& p, const S* x0, const S* ref) {
  S zero_u[Task::NU];
  for (int j = 0; j < Task::NU; ++j) zero_u[j] = S(0);
  return static_cast<double>(Task::template stage_cost<S>(p, 0, x0, zero_u, ref));
}

//! S_k = R(v_k) + λ Σ_i U_i ε̃_{k,i} / σ_j² of sample k at `update` (the reference's total[k]):
//! the noise drawn as one Philox run (z of (k, t, j) is mppi_standard_normal(..., k, t, j)),
//! v_k = clamp(U + ε_k) and each control step's rollout taken as its draws arrive. sigma, inv_var:
//! (NU); lb, ub: the task's control bounds; e: (H,NU) receives ε̃_k = v_k − U, or nullptr.
//! The rollout cost and the action term are summed separately, each in index order.
template <class Task, class S>
MISO_HD double mppi_sample_score(const typename Task::Params& p, uint64_t seed, double lambda, const double* sigma,
                                 const double* inv_var, uint32_t problem_id, uint32_t candidate, uint32_t update, int k,
                                 const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, const S* u /*(H,NU)*/, const S* lb,
                                 const S* ub, double stage0_zero, S* e /*(H,NU) or nullptr*/) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  S xs[NX], xn[NX], vt[NU];
  for (int m = 0; m < NX; ++m) xs[m] = x0[m];
  double roll = 0, action = 0;
  philox_normal_run(seed, problem_id, candidate, update, sample_noise_index<Task>(k, 0, 0), H * NU, [&](int i, double z) {
    const int t = i / NU, j = i - t * NU;
    vt[j] = mppi_perturbed<S>(u[i], sigma[j], z, lb[j], ub[j]);  // torch order: max(min(U + ε, u_max), u_min)
    const S eps = vt[j] - u[i];
    if (e) e[i] = eps;
    action += static_cast<double>(u[i]) * (lambda * static_cast<double>(eps) * inv_var[j]);
    if (j == NU - 1) {  // control step t complete
      S ua[NU];
      Task::template step<S>(p, xs, vt, xn, ua);
      const double c = static_cast<double>(Task::template stage_cost<S>(p, t, xs, ua, ref + t * NX));
      roll += t == 0 ? c - stage0_zero : c;
      for (int m = 0; m < NX; ++m) xs[m] = xn[m];
    }
  });
  roll += static_cast<double>(Task::template terminal_cost<S>(p, xs, ref + H * NX));
  return roll + action;
}

}  // namespace miso::contract
