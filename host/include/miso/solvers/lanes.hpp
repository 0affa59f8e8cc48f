// Running a task's scalar code on eight candidates at once on the CPU: S = km::Lanes<8>
// (kernels/common/lanes.hpp), one candidate per lane, each lane the float code's bits. What is shared
// by the lane solvers: which tasks can (kRunsOnLanes), which compilation runs (the baseline one, or an
// AVX2 one chosen at run time), gathering candidates into lanes and back, and the rollout on lanes.
//
// The AVX2 compilation: run_on_lanes calls the work through one function with target("avx2") and
// flatten, which inlines everything it calls into itself, so the AVX2 code exists only inside it
// (no AVX2 copy of a shared inline function can reach the generic code) and no Lanes value crosses a
// call between code compiled for different targets (their ABIs for 32-byte vectors differ).
#pragma once

#include <type_traits>

#include "kernels/common/lanes.hpp"
#include "kernels/solvers/rollout.hpp"
#include "miso/error.hpp"

namespace miso::host {

//! True for a task that declares `static constexpr bool kRunsOnLanes = true;` (kernels/tasks/task_concept.hpp).
template <class Task, class = void>
struct runs_on_lanes : std::false_type {};
#if defined(MISO_HAS_LANES)
template <class Task>
struct runs_on_lanes<Task, std::void_t<decltype(Task::kRunsOnLanes)>> : std::bool_constant<Task::kRunsOnLanes> {};
#endif

//! Candidates per lane group.
constexpr int kLanes = 8;

//! Which compilation of the lane code runs: the baseline one, or the AVX2 one (the same bits).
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

#if defined(MISO_HAS_LANES)
using LaneF = km::Lanes<kLanes>;

namespace lanes_detail {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
template <class F>
__attribute__((target("avx2"), flatten)) void call_avx2(F& work) {
  work();
}
#endif
}  // namespace lanes_detail

//! Runs work() in the chosen compilation; work passes Lanes through memory only (pointers, references).
template <class F>
void run_on_lanes(LaneKernels kernels, F&& work) {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (kernels == LaneKernels::Avx2) {
    MISO_CHECK(best_lane_kernels() == LaneKernels::Avx2, "lanes: this CPU lacks AVX2");
    lanes_detail::call_avx2(work);
    return;
  }
#else
  MISO_CHECK(kernels == LaneKernels::Generic, "lanes: AVX2 lanes need an x86-64 build");
#endif
  work();
}

//! Lane l of dst[0..count) from src[l][0..count), for l < n; lanes past n repeat the last (computed, then dropped).
inline void gather_lanes(int n, const float* const* src, int count, LaneF* dst) {
  for (int l = 0; l < kLanes; ++l) {
    const float* s = src[l < n ? l : n - 1];
    for (int e = 0; e < count; ++e) dst[e].set(l, s[e]);
  }
}
//! dst[l][0..count) from lane l of src, for l < n.
inline void scatter_lanes(int n, const LaneF* src, int count, float* const* dst) {
  for (int l = 0; l < n; ++l)
    for (int e = 0; e < count; ++e) dst[l][e] = src[e][l];
}

/*! contract::rollout on n (1..8) candidates side by side: lane l rolls u[l] (H,NU) from x0[l] along
 ref[l], writes the applied controls to u_applied[l] (may alias u[l]) and the states to x[l]
 ((H+1),NX), and J[l] = its cost; each the float rollout's bits. */
template <class Task>
void rollout_lanes(const typename Task::Params& p, int n, const float* const* x0, const float* const* ref,
                   const float* const* u, float* const* u_applied, float* const* x, float* J,
                   LaneKernels kernels = best_lane_kernels()) {
  static_assert(runs_on_lanes<Task>::value, "rollout_lanes: the task does not declare kRunsOnLanes");
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  MISO_CHECK(n >= 1 && n <= kLanes, "rollout_lanes: n = ", n, " candidates; 1 to ", kLanes, " fit a group");
  LaneF lx0[NX], lref[(H + 1) * NX], lu[H * NU], lx[(H + 1) * NX], lJ;
  gather_lanes(n, x0, NX, lx0);
  gather_lanes(n, ref, (H + 1) * NX, lref);
  gather_lanes(n, u, H * NU, lu);
  run_on_lanes(kernels, [&] { lJ = contract::rollout<Task, LaneF>(p, lx0, lref, lu, lu, lx); });
  scatter_lanes(n, lu, H * NU, u_applied);
  scatter_lanes(n, lx, (H + 1) * NX, x);
  for (int l = 0; l < n; ++l) J[l] = lJ[l];
}
#endif

}  // namespace miso::host
