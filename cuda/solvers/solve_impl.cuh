// Kernels and launcher of the CUDA solve for one task (included by solve_<task>.cu, which
// instantiate it): the device counterpart of miso/solvers/solve_task.hpp (the reference): initial
// rollouts, Λ (argmin of J or J + β·violation, ties to the lowest index, non-finite never chosen),
// refinement by box-DDP / MPPI / iLQR / CEM (MPPI with many samples and few candidates: a block per
// candidate, cuda/solvers/mppi_block.h), divergence fallback. A new optimizer adds its cases to
// refine_thread_kernel and launch_refine below (an optimizer missing here fails loudly). nvcc only.
#pragma once

#include <cuda_runtime.h>

#include "cuda/common/check.h"
#include "cuda/solvers/boxddp.cuh"
#include "cuda/solvers/cem.cuh"
#include "cuda/solvers/ilqr.cuh"
#include "cuda/solvers/mppi.cuh"
#include "cuda/solvers/mppi_block.cuh"
#include "cuda/solvers/solve.h"
#include "kernels/solvers/selection.hpp"
#include "kernels/tasks/violation.hpp"
#include "miso/error.hpp"
#include "miso/options.hpp"

namespace miso::cuda {

namespace kern {

constexpr int kBlock = 128;

template <class S>
MISO_DEV S inf_s() { return S(__longlong_as_double(0x7ff0000000000000LL)); }

//! Thread i -> candidate i of B*K: its rollout from x0 (applied controls, states, J). A
//! non-finite rollout is dropped: cost +inf, states zeroed, diverged = 1.
template <class Task, class S>
__global__ void initial_rollout_kernel(typename Task::Params p, SolveView<S> v) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const long long i = static_cast<long long>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i >= static_cast<long long>(v.B) * v.K) return;
  const long long b = i / v.K;
  S* u = v.u + i * H * NU;
  S* x = v.x + i * (H + 1) * NX;
  const S J = dev::rollout<Task, S>(p, v.x0 + b * NX, v.ref + b * (H + 1) * NX, v.candidates + i * H * NU, u, x);
  const bool ok = km::isfinite(J) && dev::all_finite(x, (H + 1) * NX);
  v.initial_cost[i] = ok ? J : inf_s<S>();
  v.cost[i] = v.initial_cost[i];
  v.iterations[i] = 0;
  v.diverged[i] = ok ? 0 : 1;
  if (!ok)
    for (int j = 0; j < (H + 1) * NX; ++j) x[j] = S(0);
}

//! Thread b -> problem b: Λ over its K candidates (select_candidate in the reference).
template <class Task, class S>
__global__ void select_kernel(typename Task::Params p, SolveView<S> v, DeviceSelection sel) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const int b = blockIdx.x * blockDim.x + threadIdx.x;
  if (b >= v.B) return;
  int best = -1;
  double best_score = 0;
  for (int k = 0; k < v.K; ++k) {
    const long long i = static_cast<long long>(b) * v.K + k;
    const double c = static_cast<double>(v.cost[i]);
    if (!contract::selection_eligible(c)) continue;
    const double violation = sel.cost_plus_violation  // the CPU's definition (kernels/tasks/violation.hpp)
                                 ? selection_violation<Task, S>(p, v.u + i * H * NU, v.x + i * (H + 1) * NX,
                                                                v.ref + static_cast<long long>(b) * (H + 1) * NX)
                                 : 0.0;
    contract::selection_step(k, contract::selection_score(c, sel.cost_plus_violation != 0, sel.beta, violation), &best,
                             &best_score);
  }
  v.selected[b] = best;
}

//! Keeps (u, x, J) if all finite, else flags the candidate (its initial rollout stays).
template <class Task, class S>
MISO_DEV void store_refined(const SolveView<S>& v, long long i, const S* u, const S* x, S J, int iters) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  v.iterations[i] = iters;
  if (km::isfinite(J) && dev::all_finite(u, H * NU) && dev::all_finite(x, (H + 1) * NX)) {
    for (int j = 0; j < H * NU; ++j) v.u[i * H * NU + j] = u[j];
    for (int j = 0; j < (H + 1) * NX; ++j) v.x[i * (H + 1) * NX + j] = x[j];
    v.cost[i] = J;
  } else {
    v.diverged[i] = 1;
  }
}

//! Item -> candidate index: multiple mode item = b*K + k; single mode item = b and k = Λ's choice.
template <class S>
MISO_DEV long long item_candidate(const SolveView<S>& v, long long item, int single, int* k_out) {
  if (single) {
    const int k = v.selected[item];
    *k_out = k;
    return k < 0 ? -1 : item * v.K + k;
  }
  *k_out = static_cast<int>(item % v.K);
  return item;
}

//! Thread -> one candidate (thread_per_candidate): the whole optimizer run in that thread, the
//! iterate in local memory.
template <class Task, class S>
__global__ void refine_thread_kernel(typename Task::Params p, SolveView<S> v, dev::Options o, int single) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const long long item = static_cast<long long>(blockIdx.x) * blockDim.x + threadIdx.x;
  const long long n_items = single ? v.B : static_cast<long long>(v.B) * v.K;
  if (item >= n_items) return;
  int k = 0;
  const long long i = item_candidate(v, item, single, &k);
  if (i < 0) return;
  const long long b = i / v.K;
  const S* x0 = v.x0 + b * NX;
  const S* ref = v.ref + b * (H + 1) * NX;
  S u[H * NU], x[(H + 1) * NX], J = S(0);
  for (int j = 0; j < H * NU; ++j) u[j] = v.candidates[i * H * NU + j];
  const dev::Deadline dl = dev::Deadline::after_ns(o.wall_ns);
  int iters = 0;
  switch (static_cast<Optimizer>(o.optimizer)) {
    case Optimizer::BoxDdp: iters = dev::boxddp_solve<Task, S>(p, o.boxddp, dl, x0, ref, u, x, &J); break;
    case Optimizer::Ilqr: iters = dev::ilqr_solve<Task, S>(p, o.ilqr, dl, x0, ref, u, x, &J); break;
    case Optimizer::Mppi:
      iters = dev::mppi_solve<Task, S>(p, o.mppi, dl, v.ids[b], static_cast<uint32_t>(k), x0, ref, u, x, &J,
                                       v.mppi_total + i * o.mppi.samples);
      break;
    default: J = S(__longlong_as_double(0x7ff8000000000000LL)); break;  // not launched so (launch_refine); NaN drops it
  }
  store_refined<Task, S>(v, i, u, x, J, iters);
}

//! Thread -> one candidate (thread_per_candidate, CEM): a kernel of its own, so that CEM's local
//! arrays (mean, std and the elite sums in double) do not weigh on the other solvers' registers.
template <class Task, class S>
__global__ void refine_cem_thread_kernel(typename Task::Params p, SolveView<S> v, dev::Options o, int single) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const long long item = static_cast<long long>(blockIdx.x) * blockDim.x + threadIdx.x;
  const long long n_items = single ? v.B : static_cast<long long>(v.B) * v.K;
  if (item >= n_items) return;
  int k = 0;
  const long long i = item_candidate(v, item, single, &k);
  if (i < 0) return;
  const long long b = i / v.K;
  S u[H * NU], x[(H + 1) * NX], J = S(0);
  for (int j = 0; j < H * NU; ++j) u[j] = v.candidates[i * H * NU + j];
  const dev::Deadline dl = dev::Deadline::after_ns(o.wall_ns);
  const int iters = dev::cem_solve<Task, S>(p, o.cem, dl, v.ids[b], static_cast<uint32_t>(k), v.x0 + b * NX,
                                            v.ref + b * (H + 1) * NX, u, x, &J, v.mppi_total + i * o.cem.samples);
  store_refined<Task, S>(v, i, u, x, J, iters);
}

//! Warp -> one candidate (warp_per_candidate, MPPI): lanes split the samples; lane 0 stores.
template <class Task, class S>
__global__ void refine_mppi_warp_kernel(typename Task::Params p, SolveView<S> v, dev::Options o, int single) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const long long item = (static_cast<long long>(blockIdx.x) * blockDim.x + threadIdx.x) / 32;
  const int lane = threadIdx.x % 32;
  const long long n_items = single ? v.B : static_cast<long long>(v.B) * v.K;
  if (item >= n_items) return;  // whole warps leave together (blockDim is a multiple of 32)
  int k = 0;
  const long long i = item_candidate(v, item, single, &k);
  if (i < 0) return;
  const long long b = i / v.K;
  const S* x0 = v.x0 + b * NX;
  const S* ref = v.ref + b * (H + 1) * NX;
  S u[H * NU], x[(H + 1) * NX], J = S(0);
  for (int j = 0; j < H * NU; ++j) u[j] = v.candidates[i * H * NU + j];
  const dev::Deadline dl = dev::Deadline::after_ns(o.wall_ns);
  const int iters = dev::mppi_solve_warp<Task, S>(p, o.mppi, dl, v.ids[b], static_cast<uint32_t>(k), x0, ref, u, x, &J,
                                                  v.mppi_total + i * o.mppi.samples, lane);
  if (lane == 0) store_refined<Task, S>(v, i, u, x, J, iters);
}

//! Block -> one candidate (warp_per_candidate, MPPI where mppi_block_kernel_used: many samples, few
//! candidates): the block's threads split the samples (cuda/solvers/mppi_block.cuh); the iterate and
//! its states in dynamic shared memory (layout: mppi_block_smem_bytes); thread 0 stores.
template <class Task, class S>
__global__ void __launch_bounds__(kMppiBlockThreads) refine_mppi_block_kernel(typename Task::Params p, SolveView<S> v,
                                                                               dev::Options o, int single) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  extern __shared__ __align__(16) unsigned char mppi_block_smem[];
  __shared__ int stop;
  double* red = reinterpret_cast<double*>(mppi_block_smem);
  double* part = red + kMppiBlockWarps;
  S* u = reinterpret_cast<S*>(part + kMppiBlockWarps * H * NU);
  S* x = u + H * NU;
  int k = 0;
  const long long i = item_candidate(v, blockIdx.x, single, &k);
  if (i < 0) return;  // the whole block: Λ found no finite candidate for this problem
  const long long b = i / v.K;
  for (int j = threadIdx.x; j < H * NU; j += blockDim.x) u[j] = v.candidates[i * H * NU + j];
  __syncthreads();
  const dev::Deadline dl = dev::Deadline::after_ns(o.wall_ns);
  S J = S(0);
  const int iters = dev::mppi_solve_block<Task, S>(p, o.mppi, dl, v.ids[b], static_cast<uint32_t>(k), v.x0 + b * NX,
                                                   v.ref + b * (H + 1) * NX, u, x, &J,
                                                   v.mppi_total + i * o.mppi.samples, red, part, &stop);
  if (threadIdx.x == 0) store_refined<Task, S>(v, i, u, x, J, iters);
}

//! Warp -> one candidate (warp_per_candidate, CEM): lanes split the samples; lane 0 stores. A kernel
//! of its own, like refine_cem_thread_kernel.
template <class Task, class S>
__global__ void refine_cem_warp_kernel(typename Task::Params p, SolveView<S> v, dev::Options o, int single) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const long long item = (static_cast<long long>(blockIdx.x) * blockDim.x + threadIdx.x) / 32;
  const int lane = threadIdx.x % 32;
  const long long n_items = single ? v.B : static_cast<long long>(v.B) * v.K;
  if (item >= n_items) return;  // whole warps leave together (blockDim is a multiple of 32)
  int k = 0;
  const long long i = item_candidate(v, item, single, &k);
  if (i < 0) return;
  const long long b = i / v.K;
  S u[H * NU], x[(H + 1) * NX], J = S(0);
  for (int j = 0; j < H * NU; ++j) u[j] = v.candidates[i * H * NU + j];
  const dev::Deadline dl = dev::Deadline::after_ns(o.wall_ns);
  const int iters = dev::cem_solve_warp<Task, S>(p, o.cem, dl, v.ids[b], static_cast<uint32_t>(k), v.x0 + b * NX,
                                                 v.ref + b * (H + 1) * NX, u, x, &J, v.mppi_total + i * o.cem.samples, lane);
  if (lane == 0) store_refined<Task, S>(v, i, u, x, J, iters);
}

//! Block (one warp) -> one candidate (warp_per_candidate, iLQR): the iterate and the policy in
//! dynamic shared memory (dev::IlqrWarpSmem); lane 0 stores.
template <class Task, class S>
__global__ void refine_ilqr_warp_kernel(typename Task::Params p, SolveView<S> v, dev::Options o, int single) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  using L = dev::IlqrWarpSmem<Task, S>;
  extern __shared__ unsigned char smem_raw[];
  S* sm = reinterpret_cast<S*>(smem_raw);
  const long long item = blockIdx.x;
  const int lane = threadIdx.x;
  int k = 0;
  const long long i = item_candidate(v, item, single, &k);
  if (i < 0) return;
  const long long b = i / v.K;
  for (int j = lane; j < H * NU; j += 32) sm[L::u + j] = v.candidates[i * H * NU + j];
  __syncwarp();
  const dev::Deadline dl = dev::Deadline::after_ns(o.wall_ns);
  S J = S(0);
  const int iters = dev::ilqr_solve_warp<Task, S>(p, o.ilqr, dl, v.x0 + b * NX, v.ref + b * (H + 1) * NX, sm, &J, lane);
  if (lane == 0) store_refined<Task, S>(v, i, sm + L::u, sm + L::x, J, iters);
}

//! Block (one warp) -> one candidate (warp_per_candidate, box-DDP): dev::BoxDdpWarpSmem in dynamic
//! shared memory; lane 0 stores.
template <class Task, class S>
__global__ void refine_boxddp_warp_kernel(typename Task::Params p, SolveView<S> v, dev::Options o, int single) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  using L = dev::BoxDdpWarpSmem<Task, S>;
  extern __shared__ unsigned char smem_raw[];
  S* sm = reinterpret_cast<S*>(smem_raw);
  const long long item = blockIdx.x;
  const int lane = threadIdx.x;
  int k = 0;
  const long long i = item_candidate(v, item, single, &k);
  if (i < 0) return;
  const long long b = i / v.K;
  for (int j = lane; j < H * NU; j += 32) sm[L::u + j] = v.candidates[i * H * NU + j];
  __syncwarp();
  const dev::Deadline dl = dev::Deadline::after_ns(o.wall_ns);
  S J = S(0);
  const int iters = dev::boxddp_solve_warp<Task, S>(p, o.boxddp, dl, v.x0 + b * NX, v.ref + b * (H + 1) * NX, sm, &J, lane);
  if (lane == 0) store_refined<Task, S>(v, i, sm + L::u, sm + L::x, J, iters);
}

inline unsigned blocks_for(long long n, int per_block) { return static_cast<unsigned>((n + per_block - 1) / per_block); }

}  // namespace kern

//! Enqueues the refinement of `items` candidates by optimizer opt in version impl (enqueue = false:
//! only answers); false when this switch has no kernel for the pair (the caller throws).
template <class Task, class S>
bool launch_refine(const typename Task::Params& p, const SolveView<S>& v, const dev::Options& o, Optimizer opt,
                   SolverImpl impl, int single, long long items, cudaStream_t stream, bool enqueue) {
  using namespace kern;
  if (impl == SolverImpl::thread_per_candidate) {
    switch (opt) {
      case Optimizer::BoxDdp: case Optimizer::Mppi: case Optimizer::Ilqr:
        if (!enqueue) return true;
        refine_thread_kernel<Task, S><<<blocks_for(items, kBlock), kBlock, 0, stream>>>(p, v, o, single);
        MISO_CUDA_CHECK_LAUNCH("refine_thread_kernel");
        return true;
      case Optimizer::Cem:
        if (!enqueue) return true;
        refine_cem_thread_kernel<Task, S><<<blocks_for(items, kBlock), kBlock, 0, stream>>>(p, v, o, single);
        MISO_CUDA_CHECK_LAUNCH("refine_cem_thread_kernel");
        return true;
    }
    return false;
  }
  if (impl != SolverImpl::warp_per_candidate) return false;
  switch (opt) {
    case Optimizer::Ilqr: {
      if (!enqueue) return true;
      constexpr size_t smem = dev::IlqrWarpSmem<Task, S>::bytes;
      MISO_CHECK(smem <= 48 * 1024, "CUDA iLQR warp_per_candidate: the task needs ", smem, " bytes of shared memory per warp");
      if (items > 0) refine_ilqr_warp_kernel<Task, S><<<static_cast<unsigned>(items), 32, smem, stream>>>(p, v, o, single);
      MISO_CUDA_CHECK_LAUNCH("refine_ilqr_warp_kernel");
      return true;
    }
    case Optimizer::BoxDdp: {
      if (!enqueue) return true;
      constexpr size_t smem = dev::BoxDdpWarpSmem<Task, S>::bytes;
      MISO_CHECK(smem <= 48 * 1024, "CUDA box-DDP warp_per_candidate: the task needs ", smem, " bytes of shared memory per warp");
      if (items > 0) refine_boxddp_warp_kernel<Task, S><<<static_cast<unsigned>(items), 32, smem, stream>>>(p, v, o, single);
      MISO_CUDA_CHECK_LAUNCH("refine_boxddp_warp_kernel");
      return true;
    }
    case Optimizer::Mppi:
      if (!enqueue) return true;
      if (mppi_block_kernel_used(o.mppi.samples, items, Task::NX, Task::NU, Task::H, sizeof(S))) {  // cuda/solvers/mppi_block.h
        constexpr size_t smem = mppi_block_smem_bytes(Task::NX, Task::NU, Task::H, sizeof(S));
        if (items > 0)
          refine_mppi_block_kernel<Task, S><<<static_cast<unsigned>(items), kMppiBlockThreads, smem, stream>>>(p, v, o, single);
        MISO_CUDA_CHECK_LAUNCH("refine_mppi_block_kernel");
        return true;
      }
      refine_mppi_warp_kernel<Task, S><<<blocks_for(items * 32, kBlock), kBlock, 0, stream>>>(p, v, o, single);
      MISO_CUDA_CHECK_LAUNCH("refine_mppi_warp_kernel");
      return true;
    case Optimizer::Cem:
      if (!enqueue) return true;
      refine_cem_warp_kernel<Task, S><<<blocks_for(items * 32, kBlock), kBlock, 0, stream>>>(p, v, o, single);
      MISO_CUDA_CHECK_LAUNCH("refine_cem_warp_kernel");
      return true;
  }
  return false;
}

//! launch_solve for one task: see solve.h.
template <class Task, class S>
void launch_solve_task(const SolveView<S>& v, const dev::Options& o, Mode mode, DeviceSelection sel, SolverImpl impl,
                       cudaStream_t stream) {
  using namespace kern;
  const typename Task::Params p{};
  const long long n = static_cast<long long>(v.B) * v.K;
  const int single = mode == Mode::Single ? 1 : 0;
  const Optimizer opt = static_cast<Optimizer>(o.optimizer);
  // The table's claim (supports) and this file's kernels must both have the pair, before anything is enqueued.
  if (!supports(opt, impl) || !launch_refine<Task, S>(p, v, o, opt, impl, single, 0, stream, false))
    throw not_on_cuda(opt, impl);
  initial_rollout_kernel<Task, S><<<blocks_for(n, kBlock), kBlock, 0, stream>>>(p, v);
  MISO_CUDA_CHECK_LAUNCH("initial_rollout_kernel");
  if (single) {
    select_kernel<Task, S><<<blocks_for(v.B, kBlock), kBlock, 0, stream>>>(p, v, sel);
    MISO_CUDA_CHECK_LAUNCH("select_kernel");
  }
  const long long items = single ? v.B : n;
  launch_refine<Task, S>(p, v, o, opt, impl, single, items, stream, true);
  if (!single) {
    select_kernel<Task, S><<<blocks_for(v.B, kBlock), kBlock, 0, stream>>>(p, v, sel);
    MISO_CUDA_CHECK_LAUNCH("select_kernel");
  }
}

#define MISO_CUDA_INSTANTIATE_SOLVE_TASK(TASK)                                                                  \
  template void launch_solve_task<TASK, float>(const SolveView<float>&, const dev::Options&, Mode, DeviceSelection, \
                                               SolverImpl, cudaStream_t);                                       \
  template void launch_solve_task<TASK, double>(const SolveView<double>&, const dev::Options&, Mode, DeviceSelection, \
                                                SolverImpl, cudaStream_t);

}  // namespace miso::cuda
