// iLQR on eight candidates at once: kernels/solvers/ilqr.hpp's iterations instantiated on
// km::Lanes<8> (kernels/common/lanes.hpp), one candidate per lane, so the Riccati recursion and the
// rollouts run as SIMD across candidates where the float solve of one candidate is a chain of 5 x 5
// products too short to vectorize. Each lane's result equals ilqr_solve<Task, float> on that
// candidate alone, bit for bit (tests/host/solvers/ilqr_lanes_test.cpp), so a batch solved this way
// is the batch solved one candidate at a time. Where the CPU has AVX2 the whole iteration is compiled
// a second time for it, inlined into one function (flatten), so no AVX2 copy of a shared inline
// function can reach the generic code.
//
// A task opts in by declaring `static constexpr bool kRunsOnLanes = true;` (kernels/tasks/
// task_concept.hpp): its templated members must then compile for Lanes, which refuses code that
// branches on a value or mixes a double into S arithmetic.
#pragma once

#include <type_traits>

#include "kernels/common/lanes.hpp"
#include "kernels/solvers/ilqr.hpp"
#include "miso/error.hpp"
#include "miso/options.hpp"
#include "miso/solvers/common.hpp"
#include "miso/solvers/ilqr.hpp"

namespace miso::host {

template <class Task, class = void>
struct runs_on_lanes : std::false_type {};
#if defined(MISO_HAS_LANES)
template <class Task>
struct runs_on_lanes<Task, std::void_t<decltype(Task::kRunsOnLanes)>> : std::bool_constant<Task::kRunsOnLanes> {};
#endif

//! Candidates per lane group.
constexpr int kIlqrLanes = 8;

//! Which compilation of the lane iteration runs: the baseline one, or the AVX2 one (same bits).
enum class LaneKernels { Generic, Avx2 };

//! AVX2 where this CPU has it, else the baseline compilation.
inline LaneKernels best_lane_kernels() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  static const bool avx2 = (__builtin_cpu_init(), __builtin_cpu_supports("avx2"));
  return avx2 ? LaneKernels::Avx2 : LaneKernels::Generic;
#else
  return LaneKernels::Generic;
#endif
}

//! The fewest candidates for which a lane group beats solving them one at a time: a group costs the
//! same whatever its lanes hold (per iteration, on the 2-core VM: 8 x 5.4 µs with AVX2, 8 x 8.5 µs
//! baseline, against 16.2 µs per candidate alone; bench/results/2026-12-18_cpu_ilqr_lanes.md).
inline int min_lanes_per_group(LaneKernels k = best_lane_kernels()) { return k == LaneKernels::Avx2 ? 3 : 5; }

#if defined(MISO_HAS_LANES)
namespace ilqr_lanes_detail {

using L = km::Lanes<kIlqrLanes>;

//! One group's inputs and scratch, lane-interleaved: element e of lane l is a[e][l].
template <class Task>
struct Group {
  static constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  L q_tr[NX], r_tr[NU], x0[NX], ref[(H + 1) * NX], u[H * NU], x[(H + 1) * NX], cost;
  L K_all[H * NU * NX], kappa_all[H * NU], u_next[H * NU];
};

template <class Task>
int iterate(const typename Task::Params& p, int iterations, const Deadline& deadline, Group<Task>& g) {
  return contract::ilqr_iterations<Task, L>(p, g.q_tr, g.r_tr, iterations, deadline, g.x0, g.ref, g.u, g.x, &g.cost,
                                            g.K_all, g.kappa_all, g.u_next);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
template <class Task>
__attribute__((target("avx2"), flatten)) int iterate_avx2(const typename Task::Params& p, int iterations,
                                                          const Deadline& deadline, Group<Task>& g) {
  return contract::ilqr_iterations<Task, L>(p, g.q_tr, g.r_tr, iterations, deadline, g.x0, g.ref, g.u, g.x, &g.cost,
                                            g.K_all, g.kappa_all, g.u_next);
}
#endif

}  // namespace ilqr_lanes_detail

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
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H, W = kIlqrLanes;
  using ilqr_lanes_detail::L;
  MISO_CHECK(n >= 1 && n <= W, "ilqr_solve_lanes: n = ", n, " candidates; 1 to ", W, " fit a group");
  MISO_CHECK(x0 && ref && u && x && cost, "ilqr_solve_lanes: null pointer argument");
  {
    miso::IlqrOptions checked = opt;  // as ilqr_solve checks them
    checked.iterations = std::max(1, opt.iterations);
    miso::validate(checked, NX, NU);
  }
  const auto q_tr = ilqr_detail::trust_region_diagonal<float, NX>(opt.state_trust_region);
  const auto r_tr = ilqr_detail::trust_region_diagonal<float, NU>(opt.input_trust_region);
  ilqr_lanes_detail::Group<Task> g;
  for (int i = 0; i < NX; ++i) g.q_tr[i] = L(q_tr(i));
  for (int j = 0; j < NU; ++j) g.r_tr[j] = L(r_tr(j));
  // Lanes past n repeat the last candidate: they compute what it computes and are dropped.
  for (int l = 0; l < W; ++l) {
    const int c = l < n ? l : n - 1;
    MISO_CHECK(x0[c] && ref[c] && u[c] && x[c], "ilqr_solve_lanes: null pointer for candidate ", c);
    for (int i = 0; i < NX; ++i) g.x0[i].set(l, x0[c][i]);
    for (int i = 0; i < (H + 1) * NX; ++i) g.ref[i].set(l, ref[c][i]);
    for (int i = 0; i < H * NU; ++i) g.u[i].set(l, u[c][i]);
  }
  int done;
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (kernels == LaneKernels::Avx2) {
    MISO_CHECK(best_lane_kernels() == LaneKernels::Avx2, "ilqr_solve_lanes: this CPU lacks AVX2");
    done = ilqr_lanes_detail::iterate_avx2<Task>(p, opt.iterations, deadline, g);
  } else {
    done = ilqr_lanes_detail::iterate<Task>(p, opt.iterations, deadline, g);
  }
#else
  MISO_CHECK(kernels == LaneKernels::Generic, "ilqr_solve_lanes: AVX2 lanes need an x86-64 build");
  done = ilqr_lanes_detail::iterate<Task>(p, opt.iterations, deadline, g);
#endif
  for (int l = 0; l < n; ++l) {
    for (int i = 0; i < H * NU; ++i) u[l][i] = g.u[i][l];
    for (int i = 0; i < (H + 1) * NX; ++i) x[l][i] = g.x[i][l];
    cost[l] = g.cost[l];
  }
  return done;
}
#endif

}  // namespace miso::host
