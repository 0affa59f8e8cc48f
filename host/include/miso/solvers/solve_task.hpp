// The CPU batch driver behind miso::solve, templated on the task: initial rollouts, Λ, optimizer
// runs over B*K on miso::parallel_for (miso/parallel.hpp: no team barrier to stall on a loaded
// machine), divergence fallback. Each candidate is independent of the others, so a batch equals its
// problems solved one by one, bit for bit.
#pragma once

#include <cmath>
#include <algorithm>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "kernels/solvers/selection.hpp"
#include "miso/solvers/boxddp.hpp"
#include "miso/solvers/cem.hpp"
#include "miso/solvers/common.hpp"
#include "miso/solvers/ilqr.hpp"
#include "miso/solvers/ilqr_lanes.hpp"
#include "miso/solvers/lanes.hpp"
#include "miso/solvers/mppi.hpp"
#include "kernels/tasks/violation.hpp"
#include "miso/error.hpp"
#include "miso/parallel.hpp"
#include "miso/solve.hpp"

namespace miso::host {

//! The CPU's error for an optimizer it does not implement (the table's `cpu` is false, or the switch
//! below lacks its case).
inline Error not_on_cpu(Optimizer o) {
  return Error("optimizer '" + optimizer_name(o) + "' is not implemented on the CPU backend");
}

//! Runs the configured optimizer on one candidate (u in/out, x out); returns iterations. A new
//! optimizer adds its row to the table (host/core/options.cpp) and its case here.
template <class Task, class S>
int run_optimizer(const typename Task::Params& p, const SolverOptions& o, const CandidateContext& ctx, const S* x0,
                  const S* ref, S* u, S* x, S* cost) {
  switch (o.optimizer) {
    case Optimizer::BoxDdp: return boxddp_solve<Task, S>(p, o.boxddp, ctx, x0, ref, u, x, cost);
    case Optimizer::Mppi: return mppi_solve<Task, S>(p, o.mppi, ctx, x0, ref, u, x, cost);
    case Optimizer::Ilqr: return ilqr_solve<Task, S>(p, o.ilqr, ctx, x0, ref, u, x, cost);
    case Optimizer::Cem: return cem_solve<Task, S>(p, o.cem, ctx, x0, ref, u, x, cost);
  }
  throw not_on_cpu(o.optimizer);
}

//! Λ's score (kernels/solvers/selection.hpp), or the user's callable under Custom.
template <class Task, class S>
double selection_score(const Selection<S>& sel, const CandidateView<S>& c) {
  if (sel.kind == Selection<S>::Kind::Custom) return sel.score(c);
  return contract::selection_score(c.cost, sel.kind == Selection<S>::Kind::CostPlusViolation, sel.beta, c.violation);
}

//! Λ over candidates [b*K, b*K+K) of r; ties go to the lowest index; returns -1 if none is finite.
template <class Task, class S>
int select_candidate(const typename Task::Params& p, const Selection<S>& sel, const SolveResult<S>& r, const S* ref, int b) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  int best = -1;
  double best_score = std::numeric_limits<double>::infinity();
  for (int k = 0; k < r.K; ++k) {
    const size_t i = static_cast<size_t>(b) * r.K + k;
    if (!contract::selection_eligible(double(r.cost[i]))) continue;
    CandidateView<S> c;
    c.problem = b;
    c.candidate = k;
    c.controls = r.controls.data() + i * H * NU;
    c.states = r.states.data() + i * (H + 1) * NX;
    c.cost = r.cost[i];
    if (sel.kind != Selection<S>::Kind::MinCost) c.violation = selection_violation<Task, S>(p, c.controls, c.states, ref);
    contract::selection_step(k, selection_score<Task, S>(sel, c), &best, &best_score);
  }
  return best;
}

//! pb is assumed validated against Task; candidates (B,K,H,NU) finite.
template <class Task, class S>
SolveResult<S> solve_task(const typename Task::Params& p, const ProblemBatch<S>& pb, const S* candidates, int K,
                          const SolverOptions& o, Mode mode, const Selection<S>& sel) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const int B = pb.B;
  SolveResult<S> r = SolveResult<S>::sized(B, K, H, NX, NU);
  const size_t n = static_cast<size_t>(B) * K;
  const S inf = std::numeric_limits<S>::infinity();
  if (!optimizer_info(o.optimizer).cpu) throw not_on_cpu(o.optimizer);

  auto ref_of = [&](int b) { return pb.reference.data() + static_cast<size_t>(b) * (H + 1) * NX; };
  // Initial rollouts: the candidates' own cost J, which single mode selects on and the fallback uses.
  auto initial = [&](size_t i, S J) {
    S* x = r.states.data() + i * (H + 1) * NX;
    const bool ok = std::isfinite(double(J)) && all_finite(x, (H + 1) * NX);
    r.initial_cost[i] = ok ? J : inf;
    r.cost[i] = r.initial_cost[i];
    if (!ok) {  // dropped before any optimizer ran: no NaN is handed out, the +inf cost marks it
      std::fill(x, x + (H + 1) * NX, S(0));
      r.diverged[i] = 1;
    }
  };
  auto roll_one = [&](size_t i) {
    const int b = static_cast<int>(i / K);
    initial(i, rollout<Task, S>(p, pb.x0.data() + b * NX, ref_of(b), candidates + i * H * NU,
                                r.controls.data() + i * H * NU, r.states.data() + i * (H + 1) * NX));
  };
#if defined(MISO_HAS_LANES)
  if constexpr (std::is_same_v<S, float> && runs_on_lanes<Task>::value) {
    // Whole groups of kLanes on lanes (miso/solvers/lanes.hpp: the same bits), the rest one at a time.
    const int64_t groups = static_cast<int64_t>(n / kLanes), rest = static_cast<int64_t>(n % kLanes);
    parallel_for(groups + rest, [&](int64_t g) {
      if (g >= groups) {
        roll_one(static_cast<size_t>(groups * kLanes + (g - groups)));
        return;
      }
      const float *x0s[kLanes], *refs[kLanes], *us[kLanes];
      float *uas[kLanes], *xs[kLanes], J[kLanes];
      for (int l = 0; l < kLanes; ++l) {
        const size_t i = static_cast<size_t>(g * kLanes + l);
        const int b = static_cast<int>(i / K);
        x0s[l] = pb.x0.data() + b * NX;
        refs[l] = ref_of(b);
        us[l] = candidates + i * H * NU;
        uas[l] = r.controls.data() + i * H * NU;
        xs[l] = r.states.data() + i * (H + 1) * NX;
      }
      rollout_lanes<Task>(p, kLanes, x0s, refs, us, uas, xs, J);
      for (int l = 0; l < kLanes; ++l) initial(static_cast<size_t>(g * kLanes + l), J[l]);
    });
  } else
#endif
  {
    parallel_for(static_cast<int64_t>(n), [&](int64_t i) { roll_one(static_cast<size_t>(i)); });
  }

  // A refined candidate replaces its initial rollout unless it diverged.
  auto keep = [&](size_t i, const S* u, const S* x, S J, int iters) {
    r.iterations[i] = iters;
    if (std::isfinite(double(J)) && all_finite(u, H * NU) && all_finite(x, (H + 1) * NX)) {
      std::memcpy(r.controls.data() + i * H * NU, u, sizeof(S) * H * NU);
      std::memcpy(r.states.data() + i * (H + 1) * NX, x, sizeof(S) * (H + 1) * NX);
      r.cost[i] = J;
    } else {
      r.diverged[i] = 1;  // keep the initial rollout already stored in r
    }
  };
  auto refine = [&](size_t i) {
    const int b = static_cast<int>(i / K), k = static_cast<int>(i % K);
    CandidateContext ctx;
    ctx.problem_id = pb.ids.empty() ? static_cast<std::uint32_t>(b) : pb.ids[b];
    ctx.candidate = static_cast<std::uint32_t>(k);
    ctx.deadline = Deadline::after_ms(o.wall_ms);
    S u[H * NU], x[(H + 1) * NX];
    std::memcpy(u, candidates + i * H * NU, sizeof(u));
    S J = S(0);
    const int iters = run_optimizer<Task, S>(p, o, ctx, pb.x0.data() + b * NX, ref_of(b), u, x, &J);
    keep(i, u, x, J, iters);
  };
  // Refines the candidates at[0..m): one at a time, or, for iLQR on a task that runs on lanes,
  // kLanes at a time (miso/solvers/ilqr_lanes.hpp: the same bits, several times faster).
  auto refine_all = [&](const std::vector<size_t>& at) {
    const int64_t m = static_cast<int64_t>(at.size());
#if defined(MISO_HAS_LANES)
    if constexpr (std::is_same_v<S, float> && runs_on_lanes<Task>::value) {
      if (o.optimizer == Optimizer::Ilqr) {
        // Full groups of kLanes; a remainder too small to pay for a group runs one at a time.
        constexpr int W = kLanes;
        const int64_t rest = m % W, groups = m / W + (rest >= min_lanes_per_group() ? 1 : 0);
        const int64_t alone = m - std::min<int64_t>(m, groups * W);
        parallel_for(groups + alone, [&](int64_t g) {
          if (g >= groups) {
            refine(at[groups * W + (g - groups)]);
            return;
          }
          const int lanes = static_cast<int>(std::min<int64_t>(W, m - g * W));
          float u[W][H * NU], x[W][(H + 1) * NX], J[W];
          const float *x0s[W], *refs[W];
          float *us[W], *xs[W];
          for (int l = 0; l < lanes; ++l) {
            const size_t i = at[g * W + l];
            const int b = static_cast<int>(i / K);
            std::memcpy(u[l], candidates + i * H * NU, sizeof(u[l]));
            x0s[l] = pb.x0.data() + b * NX;
            refs[l] = ref_of(b);
            us[l] = u[l];
            xs[l] = x[l];
          }
          const int iters = ilqr_solve_lanes<Task>(p, o.ilqr, Deadline::after_ms(o.wall_ms), lanes, x0s, refs, us, xs, J);
          for (int l = 0; l < lanes; ++l) keep(at[g * W + l], u[l], x[l], J[l], iters);
        });
        return;
      }
    }
#endif
    parallel_for(m, [&](int64_t j) { refine(at[j]); });
  };

  std::vector<size_t> at;
  if (mode == Mode::Multiple) {
    at.resize(n);
    for (size_t i = 0; i < n; ++i) at[i] = i;
    refine_all(at);
    for (int b = 0; b < B; ++b) r.selected[b] = select_candidate<Task, S>(p, sel, r, ref_of(b), b);
  } else {
    for (int b = 0; b < B; ++b) {
      r.selected[b] = select_candidate<Task, S>(p, sel, r, ref_of(b), b);
      if (r.selected[b] >= 0) at.push_back(static_cast<size_t>(b) * K + r.selected[b]);
    }
    refine_all(at);
  }
  for (int b = 0; b < B; ++b)
    MISO_CHECK(r.selected[b] >= 0, "problem ", b, ": no candidate has a finite cost (every rollout diverged)");
  return r;
}

}  // namespace miso::host
