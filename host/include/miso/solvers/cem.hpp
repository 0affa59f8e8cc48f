// The cross-entropy method for one candidate on the CPU, header-only over the task concept
// (kernels/tasks/task_concept.hpp). The reference the CUDA CEM (cuda/solvers/cem.cuh) is tested
// against: both draw the samples with kernels/solvers/noise.hpp (the same Philox index map and
// clamp), keep the mean and std in double and sum the elite statistics in double.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include "kernels/common/math.hpp"
#include "kernels/solvers/noise.hpp"
#include "miso/options.hpp"
#include "miso/solvers/common.hpp"

namespace miso::host {

//! Per-control initial std (opt.init_std, or contract::kCemDefaultStd for every control when empty).
template <class Task>
inline void cem_init_std(const miso::CemOptions& opt, double* std0 /*(NU)*/) {
  for (int j = 0; j < Task::NU; ++j) std0[j] = opt.init_std.empty() ? ::miso::contract::kCemDefaultStd : opt.init_std[j];
}

/*! One candidate. u: (H,NU) the initial sequence in, the result out; x: ((H+1),NX) out = the rollout
 of the returned u from x0; *cost: its J (host::rollout). Returns the iterations run (opt.iterations,
 or fewer once ctx.deadline has passed, read after each full iteration; always >= 1).

 The standard CEM for MPC (mbrl-lib's CEMOptimizer, pytorch-cem) over the H·NU controls, a
 diagonal Gaussian with mean μ (from u) and std σ (σ_{t,j} = opt.init_std[j]), N = opt.samples:
   per iteration i = 0..iterations-1, per sample k = 0..N-1:
     v_{k,t,j} = clamp(S(μ_{t,j} + σ_{t,j} z), lb_j, ub_j),  z = cem_standard_normal(seed, problem_id,
                 candidate, i, k, t, j)                      (kernels/solvers/noise.hpp)
     J_k = J(v_k)                                            (host::rollout; a non-finite J_k is +inf)
   elites E = the n_e = max(1, ceil(elite_fraction N)) lowest J_k that are finite (ties by lower k;
   fewer when fewer are finite; none: μ and σ stay),
     m = Σ_E v / |E|,  s = sqrt(Σ_E (v − m)² / |E|)   (population std, so one elite gives s = 0, not
                                                       NaN; sums in double over E in k order)
     μ ← α μ + (1 − α) m,  σ ← α σ + (1 − α) s          (α = opt.momentum, on the std as pytorch-cem)
 The result is the lowest-J sequence among the initial u, every sample drawn and the final mean
 S(μ) (ties to the earliest, in that order), so J(result) <= J(u) whenever J(u) is finite and a
 sample or mean never wins with a non-finite J. mbrl-lib returns the best sample seen, pytorch-cem
 the final mean; this keeps both candidates, and the initial one, which MISO's candidates need.
*/
template <class Task, class S>
int cem_solve(const typename Task::Params& p, const miso::CemOptions& opt, const CandidateContext& ctx,
              const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H, HU = H * NU;
  miso::validate(opt, NU, H);
  const int N = opt.samples;
  const int n_elite = ::miso::contract::cem_elite_count(opt.elite_fraction, N);
  double std0[NU];
  cem_init_std<Task>(opt, std0);
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);

  std::vector<double> mean(HU), sd(HU);
  for (int i = 0; i < HU; ++i) { mean[i] = static_cast<double>(u[i]); sd[i] = std0[i % NU]; }
  std::vector<S> best(u, u + HU), v(static_cast<size_t>(N) * HU), ua(HU), xs((H + 1) * NX);
  auto J_of = [&](const S* seq) {
    const double J = static_cast<double>(rollout<Task, S>(p, x0, ref, seq, ua.data(), xs.data()));
    return km::isfinite(J) ? J : INFINITY;
  };
  double best_J = J_of(u);
  std::vector<double> J(N);
  std::vector<int> order(N);
  std::vector<char> elite(N);

  int done = 0;
  for (int it = 0; it < opt.iterations; ++it) {
    for (int k = 0; k < N; ++k) {
      S* vk = v.data() + static_cast<size_t>(k) * HU;
      for (int t = 0; t < H; ++t)
        for (int j = 0; j < NU; ++j) {
          const int i = t * NU + j;
          const double z = ::miso::contract::cem_standard_normal<Task>(opt.seed, ctx.problem_id, ctx.candidate,
                                                                       static_cast<std::uint32_t>(it), k, t, j);
          vk[i] = ::miso::contract::cem_sample<S>(mean[i], sd[i], z, lb[j], ub[j]);
        }
      J[k] = J_of(vk);
      if (J[k] < best_J) { best_J = J[k]; std::copy(vk, vk + HU, best.begin()); }
    }
    // Elites: the first n_elite finite costs of a stable sort by J (ties by lower k); their sums run in k order.
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return J[a] < J[b]; });
    std::fill(elite.begin(), elite.end(), 0);
    int n_e = 0;
    for (; n_e < n_elite && km::isfinite(J[order[n_e]]); ++n_e) elite[order[n_e]] = 1;
    if (n_e > 0) {
      for (int i = 0; i < HU; ++i) {
        double m = 0;
        for (int k = 0; k < N; ++k)
          if (elite[k]) m += static_cast<double>(v[static_cast<size_t>(k) * HU + i]);
        m /= n_e;
        double var = 0;
        for (int k = 0; k < N; ++k)
          if (elite[k]) {
            const double d = static_cast<double>(v[static_cast<size_t>(k) * HU + i]) - m;
            var += d * d;
          }
        const double s = std::sqrt(var / n_e);
        mean[i] = opt.momentum * mean[i] + (1.0 - opt.momentum) * m;
        sd[i] = opt.momentum * sd[i] + (1.0 - opt.momentum) * s;
      }
    }
    ++done;
    if (ctx.deadline.passed()) break;
  }

  std::vector<S> final_mean(HU);
  for (int i = 0; i < HU; ++i) final_mean[i] = S(mean[i]);
  if (J_of(final_mean.data()) < best_J) best = final_mean;
  std::copy(best.begin(), best.end(), u);
  *cost = rollout<Task, S>(p, x0, ref, u, ua.data(), x);
  return done;
}

}  // namespace miso::host
