// LayerNorm without bias on the GPU (cuda/nn/train_layers.h): one warp per row, lanes over channels;
// dw from per-block partial sums added in a fixed order. Must match host/nn/layers.cpp; tested in
// tests/cuda/train_layers_test.cpp.
#include "cuda/nn/train_common.cuh"

namespace miso::cuda::train {

namespace {
template <class S> struct LnDw {  // dy * xhat, as the CPU's dw sum
  const S* dout; const S* inp; const S* mean; const S* rstd; int C;
  __device__ S operator()(int64_t r, int c) const { return dout[r * C + c] * (inp[r * C + c] - mean[r]) * rstd[r]; }
};
}  // namespace

// ---- layernorm: one warp per row, lanes over channels (coalesced) ----
constexpr int kLnWarps = 8;          // warps per block
constexpr int kLnRowsPerBlock = 64;  // backward: rows per block, i.e. per partial sum of dw
constexpr size_t kLnMaxPartSmem = 48 * 1024;

template <class S>
__global__ void __launch_bounds__(kLnWarps * 32) layernorm_forward_kernel(S* out, S* mean, S* rstd, const S* inp, const S* w, int N, int C) {
  const int lane = threadIdx.x % 32;
  const int64_t row = blockIdx.x * static_cast<int64_t>(kLnWarps) + threadIdx.x / 32;
  if (row >= N) return;  // whole warps leave together: the shuffles below see full warps
  const S* x = inp + row * C;
  S m = 0;
  for (int c = lane; c < C; c += 32) m += x[c];
  m = warp_sum(m) / S(C);
  S v = 0;
  for (int c = lane; c < C; c += 32) { const S d = x[c] - m; v += d * d; }
  v = warp_sum(v) / S(C);
  const S r = S(1) / dev_sqrt(v + S(1e-5));
  S* y = out + row * C;
  for (int c = lane; c < C; c += 32) y[c] = (x[c] - m) * r * w[c];
  if (lane == 0) { mean[row] = m; rstd[row] = r; }
}

// dinp for kLnRowsPerBlock rows; with part != nullptr also this block's partial dw (C), summed per warp
// in shared memory (lane owns channels lane, lane + 32, ...: no conflicts) and then over warps in order.
template <class S>
__global__ void __launch_bounds__(kLnWarps * 32) layernorm_backward_kernel(S* dinp, S* part, const S* dout, const S* inp, const S* w,
                                                                            const S* mean, const S* rstd, int N, int C) {
  extern __shared__ __align__(16) unsigned char ln_smem[];
  S* acc = reinterpret_cast<S*>(ln_smem);  // (kLnWarps, C) when part
  const int lane = threadIdx.x % 32, warp = threadIdx.x / 32;
  if (part)
    for (int i = threadIdx.x; i < kLnWarps * C; i += blockDim.x) acc[i] = 0;
  __syncthreads();
  const int64_t r0 = blockIdx.x * static_cast<int64_t>(kLnRowsPerBlock), r1 = min(r0 + kLnRowsPerBlock, static_cast<int64_t>(N));
  for (int64_t row = r0 + warp; row < r1; row += kLnWarps) {
    const S* x = inp + row * C;
    const S* dy = dout + row * C;
    S* dx = dinp + row * C;
    const S m = mean[row], r = rstd[row];
    // dx = r * (dy w - mean(dy w) - xhat * mean(dy w xhat)), as the CPU
    S a = 0, b = 0;
    for (int c = lane; c < C; c += 32) {
      const S xhat = (x[c] - m) * r, dn = dy[c] * w[c];
      a += dn;
      b += dn * xhat;
    }
    a = warp_sum(a) / S(C);
    b = warp_sum(b) / S(C);
    for (int c = lane; c < C; c += 32) {
      const S xhat = (x[c] - m) * r;
      dx[c] += r * (dy[c] * w[c] - a - xhat * b);
      if (part) acc[warp * C + c] += dy[c] * (x[c] - m) * r;
    }
  }
  if (!part) return;  // uniform over the block
  __syncthreads();
  for (int c = threadIdx.x; c < C; c += blockDim.x) {
    S sum = 0;
    for (int k = 0; k < kLnWarps; ++k) sum += acc[k * C + c];
    part[blockIdx.x * static_cast<int64_t>(C) + c] = sum;
  }
}

int64_t layernorm_backward_work(int N, int C) {
  return static_cast<int64_t>((std::max(N, 0) + kLnRowsPerBlock - 1) / kLnRowsPerBlock) * std::max(C, 0);
}

template <class S>
void layernorm_forward(S* out, S* mean, S* rstd, const S* inp, const S* w, int N, int C, cudaStream_t s) {
  MISO_CHECK(N >= 0 && C > 0, "cuda layernorm_forward: need N >= 0, C > 0 (got N ", N, ", C ", C, ")");
  if (N == 0) return;
  layernorm_forward_kernel<<<(N + kLnWarps - 1) / kLnWarps, kLnWarps * 32, 0, s>>>(out, mean, rstd, inp, w, N, C);
  MISO_CUDA_CHECK_LAUNCH("layernorm_forward_kernel");
}

template <class S>
void layernorm_backward(S* dinp, S* dw, const S* dout, const S* inp, const S* w, const S* mean, const S* rstd, int N, int C,
                        GradientMode mode, cudaStream_t s, S* work) {
  MISO_CHECK(N >= 0 && C > 0, "cuda layernorm_backward: need N >= 0, C > 0 (got N ", N, ", C ", C, ")");
  const int blocks = (N + kLnRowsPerBlock - 1) / kLnRowsPerBlock;
  const size_t part_smem = sizeof(S) * kLnWarps * C;
  const bool partials = mode != GradientMode::Ignore && work != nullptr && part_smem <= kLnMaxPartSmem;
  if (blocks > 0) {
    layernorm_backward_kernel<<<blocks, kLnWarps * 32, partials ? part_smem : 0, s>>>(dinp, partials ? work : nullptr, dout, inp, w, mean,
                                                                                       rstd, N, C);
    MISO_CUDA_CHECK_LAUNCH("layernorm_backward_kernel");
  }
  if (mode == GradientMode::Ignore) return;
  if (partials) colsum(dw, blocks, C, RowsOf<S>{work, C}, S(1), mode, s);
  else colsum(dw, N, C, LnDw<S>{dout, inp, mean, rstd, C}, S(1), mode, s);
  MISO_CUDA_CHECK_LAUNCH("layernorm_backward dw colsum_kernel");
}

template void layernorm_forward<float>(float*, float*, float*, const float*, const float*, int, int, cudaStream_t);
template void layernorm_forward<double>(double*, double*, double*, const double*, const double*, int, int, cudaStream_t);
template void layernorm_backward<float>(float*, float*, const float*, const float*, const float*, const float*, const float*, int, int,
                                        GradientMode, cudaStream_t, float*);
template void layernorm_backward<double>(double*, double*, const double*, const double*, const double*, const double*, const double*,
                                         int, int, GradientMode, cudaStream_t, double*);

}  // namespace miso::cuda::train
