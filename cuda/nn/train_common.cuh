// Internal to cuda/nn/train_*.cu (the layers of cuda/nn/train_layers.h): launch shapes, device math by
// type, warp reductions, the one elementwise kernel and the fixed-order column sum they share. An
// unnamed namespace: each layer's file gets its own copies, as when the layers were one file.
#pragma once

#include <cuda_runtime.h>

#include <algorithm>
#include <cstdint>
#include <string>

#include "cuda/common/check.h"
#include "cuda/nn/train_layers.h"
#include "miso/error.hpp"

namespace miso::cuda {
namespace {

constexpr int kThreads = 256;

// Grid for a grid-stride loop over n elements (the cap keeps huge n legal; the loop covers the rest).
inline unsigned grid_for(int64_t n) { return static_cast<unsigned>(std::clamp<int64_t>((n + kThreads - 1) / kThreads, 1, 1 << 20)); }

__device__ inline float dev_erf(float x) { return erff(x); }
__device__ inline double dev_erf(double x) { return erf(x); }
__device__ inline float dev_exp(float x) { return expf(x); }
__device__ inline double dev_exp(double x) { return exp(x); }
__device__ inline float dev_sqrt(float x) { return sqrtf(x); }
__device__ inline double dev_sqrt(double x) { return sqrt(x); }
__device__ inline float dev_tanh(float x) { return tanhf(x); }
__device__ inline double dev_tanh(double x) { return tanh(x); }

// Butterfly sums: lane l adds a_l + a_{l^o}, the same two numbers as its partner (addition commutes
// exactly), so every lane ends with the same bits.
template <class S>
__device__ inline S warp_sum(S v) {
  for (int o = 16; o > 0; o >>= 1) v += __shfl_xor_sync(0xffffffffu, v, o);
  return v;
}
template <class S>
__device__ inline S warp_max(S v) {
  for (int o = 16; o > 0; o >>= 1) {
    const S u = __shfl_xor_sync(0xffffffffu, v, o);
    v = u > v ? u : v;
  }
  return v;
}

// One kernel for every elementwise step: f(i) for i in [0, n).
template <class F>
__global__ void for_each_kernel(int64_t n, F f) {
  for (int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; i < n; i += static_cast<int64_t>(gridDim.x) * blockDim.x) f(i);
}
// Launches only; the caller checks with MISO_CUDA_CHECK_LAUNCH under its own name.
template <class F>
void for_each(int64_t n, F f, cudaStream_t s) {
  if (n > 0) for_each_kernel<<<grid_for(n), kThreads, 0, s>>>(n, f);
}
// An elementwise layer of n values: the size check, the launch, the launch check, under `name`.
template <class F>
void elementwise(const char* name, int64_t n, F f, cudaStream_t s) {
  MISO_CHECK(n >= 0, "cuda ", name, ": n = ", n, " < 0");
  for_each(n, f, s);
  const cudaError_t e = cudaGetLastError();
  if (e != cudaSuccess) detail::throw_cuda_error(e, (std::string("launch of ") + name).c_str(), __FILE__, __LINE__);
}

// ---- column sums: out[c] (+)= scale * sum_r f(r, c), r in [0, rows), c in [0, cols) ----
// A block owns 32 columns (coalesced row reads); its kColY thread rows take r = y, y + kColY, ... and
// are then added in the order y = 0, 1, ...: the order depends on rows alone.
constexpr int kColX = 32, kColY = 16;
template <class S, class F>
__global__ void __launch_bounds__(kColX * kColY) colsum_kernel(S* out, int64_t rows, int cols, F f, S scale, bool accumulate) {
  __shared__ S part[kColY][kColX + 1];
  const int c = blockIdx.x * kColX + threadIdx.x;
  S acc = 0;
  if (c < cols)
    for (int64_t r = threadIdx.y; r < rows; r += kColY) acc += f(r, c);
  part[threadIdx.y][threadIdx.x] = acc;
  __syncthreads();
  if (threadIdx.y == 0 && c < cols) {
    S sum = 0;
    for (int y = 0; y < kColY; ++y) sum += part[y][threadIdx.x];
    const S v = scale * sum;
    out[c] = accumulate ? out[c] + v : v;
  }
}
template <class S, class F>
void colsum(S* out, int64_t rows, int cols, F f, S scale, nn::GradientMode mode, cudaStream_t s) {
  if (cols <= 0 || mode == nn::GradientMode::Ignore) return;
  colsum_kernel<<<(cols + kColX - 1) / kColX, dim3(kColX, kColY), 0, s>>>(out, rows, cols, f, scale, mode == nn::GradientMode::Accumulate);
}
template <class S> struct RowsOf {  // element (r, c) of a row-major matrix with leading dimension ld
  const S* a; int64_t ld;
  __device__ S operator()(int64_t r, int c) const { return a[r * ld + c]; }
};

}  // namespace
}  // namespace miso::cuda
