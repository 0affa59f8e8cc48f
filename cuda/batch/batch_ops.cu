// Device-wide batch operations (cuda/batch/batch_ops.h): hand-written kernels and Thrust versions.
#include "cuda/batch/batch_ops.h"

#include <thrust/copy.h>
#include <thrust/device_ptr.h>
#include <thrust/execution_policy.h>
#include <thrust/iterator/constant_iterator.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/iterator/discard_iterator.h>
#include <thrust/iterator/transform_iterator.h>
#include <thrust/iterator/transform_output_iterator.h>
#include <thrust/iterator/zip_iterator.h>
#include <thrust/reduce.h>
#include <thrust/scatter.h>
#include <thrust/sort.h>
#include <thrust/tuple.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "cuda/common/check.h"
#include "kernels/common/philox.hpp"
#include "kernels/solvers/selection.hpp"
#include "miso/error.hpp"

namespace miso::cuda {

const char* batch_impl_name(BatchImpl impl) { return impl == BatchImpl::thrust ? "thrust" : "kernel"; }

namespace {

//! Thrust's temporary storage from the workspace: one block per call (Thrust asks once or twice per
//! algorithm; each request is carved from the front, freed all at once when the call returns).
struct WorkspaceAllocator {
  using value_type = char;
  BatchWorkspace* ws;
  size_t offset;  // bytes already handed out (after the caller's own arrays)
  char* allocate(std::ptrdiff_t n) {
    const size_t need = offset + (static_cast<size_t>(n) + 255) / 256 * 256;
    MISO_CHECK(need <= ws->bytes.size(), "BatchWorkspace: Thrust asked for ", n, " bytes beyond the reserved ", ws->bytes.size(),
               " (reserve more before the call)");
    char* p = reinterpret_cast<char*>(ws->bytes.data()) + offset;
    offset = need;
    return p;
  }
  void deallocate(char*, size_t) {}
};

//! Thrust sizes its scratch by itself; this bound covers the radix sorts and reduce_by_key used
//! here (CUB's temporary storage is a few bytes per element plus a constant).
size_t thrust_scratch_bound(size_t n) { return 64 * n + (8u << 20); }

template <class S>
struct ScoredIndex {
  // (cost, k): the smaller finite cost wins, ties to the lower k; non-finite loses to any finite.
  __host__ __device__ thrust::tuple<S, int> operator()(const thrust::tuple<S, int>& a, const thrust::tuple<S, int>& b) const {
    const S ca = thrust::get<0>(a), cb = thrust::get<0>(b);
    const bool fa = km::isfinite(ca), fb = km::isfinite(cb);
    if (!fb) return a;
    if (!fa) return b;
    if (cb < ca || (cb == ca && thrust::get<1>(b) < thrust::get<1>(a))) return b;
    return a;
  }
};
struct CandidateOf {
  int K;
  __host__ __device__ int operator()(int i) const { return i % K; }
};
struct ProblemOf {
  int K;
  __host__ __device__ int operator()(int i) const { return i / K; }
};
template <class S>
struct IndexIfFinite {
  __host__ __device__ int operator()(const thrust::tuple<S, int>& t) const {
    return km::isfinite(thrust::get<0>(t)) ? thrust::get<1>(t) : -1;
  }
};

//! Thread b -> problem b (the solve's select_kernel, MinCost only).
template <class S>
__global__ void select_min_cost_kernel(const S* cost, int B, int K, int* selected) {
  const int b = blockIdx.x * blockDim.x + threadIdx.x;
  if (b >= B) return;
  int best = -1;
  double best_c = 0;  // S -> double keeps the order: the choice of the solvers' Λ (kernels/solvers/selection.hpp)
  for (int k = 0; k < K; ++k) contract::selection_step(k, double(cost[static_cast<long long>(b) * K + k]), &best, &best_c);
  selected[b] = best;
}

//! Per-block histogram in shared memory, then one atomicAdd per bin and block.
__global__ void histogram_kernel(const int* selected, int B, int K, int* counts) {
  extern __shared__ int bins[];
  for (int k = threadIdx.x; k < K; k += blockDim.x) bins[k] = 0;
  __syncthreads();
  for (int b = blockIdx.x * blockDim.x + threadIdx.x; b < B; b += gridDim.x * blockDim.x) {
    const int s = selected[b];
    if (s >= 0 && s < K) atomicAdd(&bins[s], 1);
  }
  __syncthreads();
  for (int k = threadIdx.x; k < K; k += blockDim.x)
    if (bins[k]) atomicAdd(&counts[k], bins[k]);
}

struct InRange {
  int K;
  __host__ __device__ bool operator()(int s) const { return s >= 0 && s < K; }
};

__host__ __device__ inline std::uint64_t philox_key64(std::uint64_t seed, std::uint32_t i) {
  const PhiloxCounter r = philox4x32_10(PhiloxCounter{{i, 0x5348u, 0x55u, 0x46u}},
                                        PhiloxKey{{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32)}});
  return (static_cast<std::uint64_t>(r.c[0]) << 32) | r.c[1];
}

__global__ void shuffle_keys_kernel(std::uint64_t seed, int n, std::uint64_t* keys, int* perm) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  keys[i] = philox_key64(seed, static_cast<std::uint32_t>(i));
  perm[i] = i;
}

unsigned blocks(long long n, int per) { return static_cast<unsigned>((n + per - 1) / per); }

}  // namespace

template <class S>
void select_min_cost(const S* cost, int B, int K, int* selected, BatchImpl impl, BatchWorkspace& ws, cudaStream_t stream) {
  MISO_CHECK(B >= 0 && K >= 1, "select_min_cost: need B >= 0 and K >= 1, got B = ", B, ", K = ", K);
  MISO_CHECK(static_cast<long long>(B) * K < (1ll << 31), "select_min_cost: B*K = ", static_cast<long long>(B) * K,
             " exceeds the 32-bit index range");
  if (B == 0) return;
  if (impl == BatchImpl::kernel) {
    select_min_cost_kernel<S><<<blocks(B, 128), 128, 0, stream>>>(cost, B, K, selected);
    MISO_CUDA_CHECK_LAUNCH("select_min_cost_kernel");
    return;
  }
  const long long n = static_cast<long long>(B) * K;
  ws.bytes.reserve(thrust_scratch_bound(static_cast<size_t>(n)));
  WorkspaceAllocator alloc{&ws, 0};
  auto keys = thrust::make_transform_iterator(thrust::counting_iterator<int>(0), ProblemOf{K});
  auto vals = thrust::make_zip_iterator(thrust::make_tuple(
      thrust::device_pointer_cast(cost), thrust::make_transform_iterator(thrust::counting_iterator<int>(0), CandidateOf{K})));
  auto out = thrust::make_transform_output_iterator(thrust::device_pointer_cast(selected), IndexIfFinite<S>{});
  thrust::reduce_by_key(thrust::cuda::par_nosync(alloc).on(stream), keys, keys + n, vals, thrust::make_discard_iterator(), out,
                        thrust::equal_to<int>(), ScoredIndex<S>{});
  MISO_CUDA_CHECK_LAUNCH("thrust::reduce_by_key (select_min_cost)");
}

void argmin_histogram(const int* selected, int B, int K, int* counts, BatchImpl impl, BatchWorkspace& ws, cudaStream_t stream) {
  MISO_CHECK(B >= 0 && K >= 1, "argmin_histogram: need B >= 0 and K >= 1, got B = ", B, ", K = ", K);
  MISO_CUDA_CHECK(cudaMemsetAsync(counts, 0, static_cast<size_t>(K) * sizeof(int), stream));
  if (B == 0) return;
  if (impl == BatchImpl::kernel) {
    MISO_CHECK(static_cast<size_t>(K) * sizeof(int) <= 48 * 1024, "argmin_histogram kernel: K = ", K,
               " bins exceed 48 KB of shared memory (use the thrust version)");
    const unsigned g = std::min(blocks(B, 256), 264u);  // 2 blocks per SM of an H100 is plenty for B <= 10^7
    histogram_kernel<<<g, 256, static_cast<size_t>(K) * sizeof(int), stream>>>(selected, B, K, counts);
    MISO_CUDA_CHECK_LAUNCH("histogram_kernel");
    return;
  }
  // Sort a copy of the selections, then one run per selected k: counts[k] = run length.
  const size_t copy_bytes = (static_cast<size_t>(B) * sizeof(int) + 255) / 256 * 256;
  ws.bytes.reserve(3 * copy_bytes + thrust_scratch_bound(static_cast<size_t>(B)));
  int* sorted = reinterpret_cast<int*>(ws.bytes.data());
  int* run_k = reinterpret_cast<int*>(ws.bytes.data() + copy_bytes);
  int* run_n = reinterpret_cast<int*>(ws.bytes.data() + 2 * copy_bytes);
  WorkspaceAllocator alloc{&ws, 3 * copy_bytes};
  auto pol = thrust::cuda::par_nosync(alloc).on(stream);
  auto s = thrust::device_pointer_cast(sorted);
  auto end = thrust::copy_if(pol, thrust::device_pointer_cast(selected), thrust::device_pointer_cast(selected) + B, s, InRange{K});
  thrust::sort(pol, s, end);
  auto r = thrust::reduce_by_key(pol, s, end, thrust::make_constant_iterator(1), thrust::device_pointer_cast(run_k),
                                 thrust::device_pointer_cast(run_n));
  thrust::scatter(pol, thrust::device_pointer_cast(run_n), r.second, thrust::device_pointer_cast(run_k),
                  thrust::device_pointer_cast(counts));
  MISO_CUDA_CHECK_LAUNCH("thrust (argmin_histogram)");
}

void shuffle_indices(std::uint64_t seed, int n, int* perm, BatchWorkspace& ws, cudaStream_t stream) {
  MISO_CHECK(n >= 0, "shuffle_indices: n must be >= 0, got ", n);
  if (n == 0) return;
  const size_t key_bytes = (static_cast<size_t>(n) * sizeof(std::uint64_t) + 255) / 256 * 256;
  ws.bytes.reserve(key_bytes + thrust_scratch_bound(static_cast<size_t>(n)));
  auto* keys = reinterpret_cast<std::uint64_t*>(ws.bytes.data());
  shuffle_keys_kernel<<<blocks(n, 256), 256, 0, stream>>>(seed, n, keys, perm);
  MISO_CUDA_CHECK_LAUNCH("shuffle_keys_kernel");
  WorkspaceAllocator alloc{&ws, key_bytes};
  // A radix sort: stable, so equal keys keep index order as in the reference.
  thrust::stable_sort_by_key(thrust::cuda::par_nosync(alloc).on(stream), thrust::device_pointer_cast(keys),
                             thrust::device_pointer_cast(keys) + n, thrust::device_pointer_cast(perm));
  MISO_CUDA_CHECK_LAUNCH("thrust::stable_sort_by_key (shuffle_indices)");
}

std::uint64_t shuffle_key(std::uint64_t seed, std::uint32_t i) { return philox_key64(seed, i); }

std::vector<int> shuffle_permutation_reference(std::uint64_t seed, int n) {
  MISO_CHECK(n >= 0, "shuffle_permutation_reference: n must be >= 0, got ", n);
  std::vector<int> p(static_cast<size_t>(n));
  std::iota(p.begin(), p.end(), 0);
  std::vector<std::uint64_t> k(p.size());
  for (int i = 0; i < n; ++i) k[i] = shuffle_key(seed, static_cast<std::uint32_t>(i));
  std::stable_sort(p.begin(), p.end(), [&](int a, int b) { return k[a] < k[b]; });
  return p;
}

template void select_min_cost<float>(const float*, int, int, int*, BatchImpl, BatchWorkspace&, cudaStream_t);
template void select_min_cost<double>(const double*, int, int, int*, BatchImpl, BatchWorkspace&, cudaStream_t);

}  // namespace miso::cuda
