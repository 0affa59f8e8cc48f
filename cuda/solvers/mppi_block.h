// When the CUDA MPPI runs block per candidate (cuda/solvers/mppi_block.cuh) instead of warp per
// candidate: the rule launch_refine applies inside SolverImpl::warp_per_candidate, and its shared
// memory layout, written once so the launcher, the kernel and the tests agree. g++-readable.
#pragma once

#include <cstddef>

namespace miso::cuda {

//! Threads of one MPPI block (8 warps): each takes samples tid, tid + 256, ...
inline constexpr int kMppiBlockThreads = 256;
inline constexpr int kMppiBlockWarps = kMppiBlockThreads / 32;
//! From this many samples a candidate gets a block: below it some of the block's threads would have
//! no sample at all, and the warp version (lanes over samples) keeps them busy.
inline constexpr int kMppiBlockMinSamples = 256;
//! Up to this many candidates per launch: 1024 blocks of 256 threads are about what an H100's 132
//! SMs hold at once (8 blocks of 256 each), so beyond it the warp version has as many threads in
//! flight without the block's barriers. Not yet measured on a GPU (BM_cuda_mppi_generic_cartpole,
//! python_free_tools/examples/mppi_generic_cartpole/, is the benchmark to move it by).
inline constexpr long long kMppiBlockMaxCandidates = 1024;
//! The most dynamic shared memory the block version asks for: the default limit without opt-in (48 KiB,
//! static and dynamic together) less the kernel's static `stop` flag, rounded up to 16 bytes.
inline constexpr size_t kMppiBlockMaxSmem = 48 * 1024 - 16;

//! Dynamic shared memory of one block: the reduction slots (kMppiBlockWarps doubles), each warp's
//! partial of the weighted noise sum (kMppiBlockWarps x H x NU doubles), then the iterate u (H x NU)
//! and its states ((H+1) x NX) in the solve's scalar.
inline constexpr size_t mppi_block_smem_bytes(int nx, int nu, int horizon, size_t scalar_bytes) {
  return (static_cast<size_t>(kMppiBlockWarps) * (1 + static_cast<size_t>(horizon) * nu)) * sizeof(double) +
         (static_cast<size_t>(horizon) * nu + static_cast<size_t>(horizon + 1) * nx) * scalar_bytes;
}

//! Whether an MPPI launch of `candidates` candidates with `samples` samples each runs block per
//! candidate (else warp per candidate); shape of the task and the scalar size for the memory check.
inline constexpr bool mppi_block_kernel_used(int samples, long long candidates, int nx, int nu, int horizon,
                                             size_t scalar_bytes) {
  return samples >= kMppiBlockMinSamples && candidates <= kMppiBlockMaxCandidates &&
         mppi_block_smem_bytes(nx, nu, horizon, scalar_bytes) <= kMppiBlockMaxSmem;
}

}  // namespace miso::cuda
