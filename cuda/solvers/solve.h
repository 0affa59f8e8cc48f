// The CUDA backend's solve: the same contract as miso::solve (host/include/miso/solve.hpp, whose
// CPU driver miso/solvers/solve_task.hpp is the reference), B x K candidates per launch. Two layers:
// solve() takes host arrays like the CPU API (it owns a workspace sized once per (B, K, samples)
// and reused), launch_solve() runs on device arrays only, so a caller can feed it from the fused
// Transformer forward and capture both in one CUDA graph. g++-readable: no __global__ here.
#pragma once

#include <cuda_runtime_api.h>

#include <cstdint>
#include <string>

#include "cuda/solvers/device_options.h"
#include "miso/error.hpp"
#include "miso/solve.hpp"

namespace miso::cuda {

//! Kernel versions (STYLE.md §2). thread_per_candidate: every solver, one thread owns a
//! candidate. warp_per_candidate (every solver): one warp per candidate; MPPI's and CEM's lanes split
//! the samples, iLQR's and box-DDP's lanes split the horizon (linearization) and the matrix elements
//! of the backward recursion. MPPI with many samples and few candidates (>= 256 and <= 1024:
//! cuda/solvers/mppi_block.h) runs one block of 256 threads per candidate in this version instead.
enum class SolverImpl { thread_per_candidate, warp_per_candidate };
const char* solver_impl_name(SolverImpl impl);
//! Whether the optimizer table (miso/options.hpp: cuda_thread, cuda_warp) lists o in version impl.
bool supports(Optimizer o, SolverImpl impl);
//! The error for a pair the CUDA backend does not implement: "optimizer 'x' is not implemented on
//! the CUDA backend (warp_per_candidate)".
Error not_on_cuda(Optimizer o, SolverImpl impl);
//! The shipped default: warp_per_candidate while the launch does not fill the GPU, else
//! thread_per_candidate: MPPI with >= 32 samples or <= 4096 candidates, box-DDP with <= 4096,
//! iLQR with <= 1024, CEM as MPPI (not measured). (H100, bench/results/cuda_2026-12-14_h100_kscaling.*, online presets, thread
//! / warp: box-DDP cart-pole B=64 x K=32 175 / 129 us, B=64 x K=128 184 / 412 us; iLQR driving
//! B=1024 x K=1 495 / 367 us, B=64 x K=32 453 / 634 us; MPPI reacher, 3 samples, B=1024 x K=32
//! 272 us / 1.57 ms, B=1 x K=32 177 / 98 us.)
SolverImpl default_impl(const SolverOptions& o, long long candidates);

//! Device arrays of one call (all row-major, sizes from the task and B, K).
template <class S>
struct SolveView {
  int B = 0, K = 0;
  const S* x0 = nullptr;              //!< (B, NX)
  const S* ref = nullptr;             //!< (B, H+1, NX)
  const std::uint32_t* ids = nullptr; //!< (B) MPPI stream id per problem
  const S* candidates = nullptr;      //!< (B, K, H, NU) initial controls
  S* u = nullptr;                     //!< (B, K, H, NU) out: refined controls (applied)
  S* x = nullptr;                     //!< (B, K, H+1, NX) out: their states
  S* cost = nullptr;                  //!< (B, K) out: J, +inf for a dropped candidate
  S* initial_cost = nullptr;          //!< (B, K) out
  int* iterations = nullptr;          //!< (B, K) out
  std::uint8_t* diverged = nullptr;   //!< (B, K) out
  int* selected = nullptr;            //!< (B) out: Λ's choice, -1 if no candidate is finite
  double* mppi_total = nullptr;       //!< (B, K, samples) MPPI / CEM sample scores (unused by other solvers)
};

//! Selection Λ as the device sees it (Custom is CPU-only).
struct DeviceSelection {
  int cost_plus_violation = 0;
  double beta = 0;
};
//! A host Selection (MinCost or CostPlusViolation) as the device takes it.
template <class S>
DeviceSelection device_selection(const Selection<S>& s) {
  MISO_CHECK(s.kind != Selection<S>::Kind::Custom,
             "CUDA backend: a custom selection function runs on the CPU only (use backend cpu, or MinCost / CostPlusViolation)");
  DeviceSelection d;
  d.cost_plus_violation = s.kind == Selection<S>::Kind::CostPlusViolation ? 1 : 0;
  d.beta = s.beta;
  return d;
}

//! Samples per candidate of the sample-score scratch SolveView::mppi_total: MPPI's or CEM's, 0 for the others.
int sample_scratch(const SolverOptions& o);

//! SolverOptions -> kernel POD, with the CPU solvers' checks (throws miso::Error naming the field).
dev::Options make_device_options(const SolverOptions& o, int nx, int nu, int horizon);

//! Enqueues the whole solve on `stream`: initial rollouts, Λ, refinement, Λ (no host sync, no
//! allocation). Task by name; impl must be supported for o.optimizer.
template <class S>
void launch_solve(const std::string& task, const SolveView<S>& v, const dev::Options& o, Mode mode, DeviceSelection sel,
                  SolverImpl impl, cudaStream_t stream);

//! Host-array solve with the CPU API's contract (miso::solve); impl as default_impl when omitted.
template <class S>
SolveResult<S> solve(const ProblemBatch<S>& problems, const S* candidates /*(B,K,H,NU)*/, int K, const SolverOptions& options,
                     Mode mode, const Selection<S>& selection, SolverImpl impl);
template <class S>
SolveResult<S> solve(const ProblemBatch<S>& problems, const S* candidates, int K, const SolverOptions& options, Mode mode,
                     const Selection<S>& selection = {});

//! Makes miso::solve(..., Backend::Cuda) run on the GPU for the built-in tasks (fills the registry's
//! per-task CUDA slots, miso/task_registry.hpp), registers their GPU training losses and installs the
//! GPU training engine (`miso train --backend cuda`). User tasks: cuda/register_task.cuh.
void register_backend();

//! One task's kernels, as launch_solve runs them.
template <class S>
using LaunchSolveFn = void (*)(const SolveView<S>&, const dev::Options&, Mode, DeviceSelection, SolverImpl, cudaStream_t);

//! Makes task `name` (already in the host registry, miso::register_task) solvable on the GPU:
//! launch_solve finds its kernels and Backend::Cuda routes it here. Registering again replaces.
void register_task_kernels(const std::string& name, LaunchSolveFn<float> f, LaunchSolveFn<double> d);

}  // namespace miso::cuda
