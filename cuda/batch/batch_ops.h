// Device-wide operations over a whole batch, each in two versions (STYLE.md §2): a hand-written
// kernel and a Thrust one (issue #5 item 6: the card's libraries where they fit; the benchmark
// bench/cuda/cuda_bench.cpp, BM_cuda_batch_*, says which is faster at which size):
//   select_min_cost   Λ's MinCost argmin over the K candidates of each of B problems (the reference
//                     is select_candidate in miso/solvers/solve_task.hpp: ties to the lowest index,
//                     a non-finite cost is never chosen, -1 when none is finite);
//   argmin_histogram  how often each candidate index k < K was selected (the argmin frequencies of
//                     the experiments; selections outside [0, K) are not counted);
//   shuffle_indices   a permutation of 0..n-1: indices ordered by 64-bit Philox keys of (seed, i),
//                     ties by index (shuffle_permutation_reference is the CPU definition).
// Thrust's temporary storage comes from a BatchWorkspace that grows once and is reused, so no
// call allocates after the first at a given size. All calls are asynchronous on `stream`.
// g++-readable: no Thrust or __global__ here.
#pragma once

#include <cuda_runtime_api.h>

#include <cstdint>
#include <vector>

#include "cuda/common/buffer.h"

namespace miso::cuda {

enum class BatchImpl { kernel, thrust };
const char* batch_impl_name(BatchImpl impl);

//! Scratch for the Thrust versions (and the shuffle's keys); grows, never shrinks.
struct BatchWorkspace {
  DeviceBuffer<unsigned char> bytes;
};

template <class S>
void select_min_cost(const S* cost /*(B,K)*/, int B, int K, int* selected /*(B)*/, BatchImpl impl, BatchWorkspace& ws,
                     cudaStream_t stream);

//! counts (K) <- number of b with selected[b] == k.
void argmin_histogram(const int* selected /*(B)*/, int B, int K, int* counts /*(K)*/, BatchImpl impl, BatchWorkspace& ws,
                      cudaStream_t stream);

//! perm (n) <- the permutation of shuffle_permutation_reference(seed, n). Thrust only (a radix sort).
void shuffle_indices(std::uint64_t seed, int n, int* perm /*(n)*/, BatchWorkspace& ws, cudaStream_t stream);

//! The 64-bit key of index i (Philox4x32-10 of counter (i, 0x5348, 0x55, 0x46), key seed).
std::uint64_t shuffle_key(std::uint64_t seed, std::uint32_t i);
//! CPU definition of the device shuffle: 0..n-1 stably sorted by shuffle_key(seed, i).
std::vector<int> shuffle_permutation_reference(std::uint64_t seed, int n);

}  // namespace miso::cuda
