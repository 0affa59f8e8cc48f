// iLQR on eight candidates at once: kernels/solvers/ilqr.hpp's iterations instantiated on
// km::Lanes<8> (kernels/common/lanes.hpp), one candidate per lane, so the Riccati recursion and the
// rollouts run as SIMD across candidates where the float solve of one candidate is a chain of 5 x 5
// products too short to vectorize. Each lane's result equals ilqr_solve<Task, float> on that
// candidate alone, bit for bit (tests/host/solvers/ilqr_lanes_test.cpp), so a batch solved this way
// is the batch solved one candidate at a time. Where the CPU has AVX2 the whole iteration is compiled
// a second time for it (miso/solvers/lanes.hpp: run_on_lanes). A task opts in by declaring
// `static constexpr bool kRunsOnLanes = true;` (kernels/tasks/task_concept.hpp): its templated members
// must then compile for Lanes, which refuses code that branches on a value or mixes a double into S
// arithmetic.
#pragma once

#include <type_traits>

#include "kernels/solvers/ilqr.hpp"
#include "miso/error.hpp"
#include "miso/options.hpp"
#include "miso/solvers/common.hpp"
#include "miso/solvers/ilqr.hpp"
#include "miso/solvers/lanes.hpp"

namespace miso::host {

//! The fewest candidates for which a lane group beats solving them one at a time: a group costs the
//! same whatever its lanes hold (per iteration, on the 2-core VM: 8 x 5.4 µs with AVX2, 8 x 8.5 µs
//! baseline, against 16.2 µs per candidate alone; bench/results/2026-12-18_cpu_ilqr_lanes.md).
inline int min_lanes_per_group(LaneKernels k = best_lane_kernels()) { return k == LaneKernels::Avx2 ? 3 : 5; }

#if defined(MISO_HAS_LANES)
/*! iLQR on n (1..8) candidates side by side, lane l the candidate (x0[l], ref[l], u[l]): u[l] (H,NU)
 the initial inputs in, the final iterate's out; x[l] ((H+1),NX) its states and cost[l] its J out,
 each equal to ilqr_solve<Task, float>(p, opt, ctx, x0[l], ref[l], u[l], x[l], &cost[l]) without a
 deadline. Every lane runs the same iterations: max(1, opt.iterations), or fewer once deadline has
 passed (read after each full iteration, for the group). Returns the iterations run. A lane that
 diverges (NaN, inf) does not touch the others: lanes share no arithmetic. */
template <class Task>
int ilqr_solve_lanes(const typename Task::Params& p, const miso::IlqrOptions& opt, const Deadline& deadline, int n,
                     const float* const* x0, const float* const* ref, float* const* u, float* const* x, float* cost,
                     LaneKernels kernels = best_lane_kernels()) {
  static_assert(runs_on_lanes<Task>::value, "ilqr_solve_lanes: the task does not declare kRunsOnLanes");
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  MISO_CHECK(n >= 1 && n <= kLanes, "ilqr_solve_lanes: n = ", n, " candidates; 1 to ", kLanes, " fit a group");
  MISO_CHECK(x0 && ref && u && x && cost, "ilqr_solve_lanes: null pointer argument");
  for (int l = 0; l < n; ++l)
    MISO_CHECK(x0[l] && ref[l] && u[l] && x[l], "ilqr_solve_lanes: null pointer for candidate ", l);
  {
    miso::IlqrOptions checked = opt;  // as ilqr_solve checks them
    checked.iterations = std::max(1, opt.iterations);
    miso::validate(checked, NX, NU);
  }
  const auto q_tr = ilqr_detail::trust_region_diagonal<float, NX>(opt.state_trust_region);
  const auto r_tr = ilqr_detail::trust_region_diagonal<float, NU>(opt.input_trust_region);
  struct Group {  // lane-interleaved: element e of lane l is a[e][l]
    LaneF q_tr[NX], r_tr[NU], x0[NX], ref[(H + 1) * NX], u[H * NU], x[(H + 1) * NX], cost;
    LaneF K_all[H * NU * NX], kappa_all[H * NU], u_next[H * NU];
  } g;
  for (int i = 0; i < NX; ++i) g.q_tr[i] = LaneF(q_tr(i));
  for (int j = 0; j < NU; ++j) g.r_tr[j] = LaneF(r_tr(j));
  gather_lanes(n, x0, NX, g.x0);
  gather_lanes(n, ref, (H + 1) * NX, g.ref);
  gather_lanes(n, u, H * NU, g.u);
  int done = 0;
  run_on_lanes(kernels, [&] {
    done = contract::ilqr_iterations<Task, LaneF>(p, g.q_tr, g.r_tr, opt.iterations, deadline, g.x0, g.ref, g.u, g.x,
                                                  &g.cost, g.K_all, g.kappa_all, g.u_next);
  });
  scatter_lanes(n, g.u, H * NU, u);
  scatter_lanes(n, g.x, (H + 1) * NX, x);
  for (int l = 0; l < n; ++l) cost[l] = g.cost[l];
  return done;
}
#endif

}  // namespace miso::host
