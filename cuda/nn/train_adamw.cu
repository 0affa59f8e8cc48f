// The optimizer step on the GPU (cuda/nn/train_layers.h): torch's AdamW in float, bit for bit as
// host/nn/adamw.cpp under -fmad=false, and clip_grad_norm_ with a fixed-shape double sum. Tested in
// tests/cuda/train_layers_test.cpp.
#include <cmath>

#include "cuda/nn/train_common.cuh"

namespace miso::cuda::train {

// ---- AdamW and clipping (float) ----
namespace {
struct AdamWConsts {
  float decay, step_size, bc2_sqrt, one_minus_b1, b2, one_minus_b2, eps;
};
__global__ void adamw_kernel(AdamWConsts k, float* params, float* m, float* v, const float* grads, const uint8_t* trainable, int64_t n) {
  for (int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; i < n; i += static_cast<int64_t>(gridDim.x) * blockDim.x) {
    if (trainable && !trainable[i]) continue;
    const float g = grads[i];
    float p = params[i] * k.decay;
    float mi = m[i];
    mi += (g - mi) * k.one_minus_b1;
    const float vi = v[i] * k.b2 + k.one_minus_b2 * g * g;
    const float denom = sqrtf(vi) / k.bc2_sqrt + k.eps;
    p -= k.step_size * (mi / denom);
    params[i] = p;
    m[i] = mi;
    v[i] = vi;
  }
}

constexpr int kClipThreads = 256, kClipMaxBlocks = 1024, kClipPerThread = 8;
int clip_blocks(int64_t n) {
  return static_cast<int>(std::clamp<int64_t>((n + kClipThreads * kClipPerThread - 1) / (kClipThreads * kClipPerThread), 1, kClipMaxBlocks));
}
// Fixed-shape tree over the block's kClipThreads values; returns the sum in thread 0.
__device__ double block_sum(double v, double* sm) {
  sm[threadIdx.x] = v;
  __syncthreads();
  for (int o = kClipThreads / 2; o > 0; o >>= 1) {
    if (threadIdx.x < o) sm[threadIdx.x] += sm[threadIdx.x + o];
    __syncthreads();
  }
  return sm[0];
}
__global__ void __launch_bounds__(kClipThreads) sumsq_partials_kernel(const float* g, int64_t n, double* work) {
  __shared__ double sm[kClipThreads];
  double acc = 0;
  for (int64_t i = blockIdx.x * static_cast<int64_t>(kClipThreads) + threadIdx.x; i < n; i += static_cast<int64_t>(gridDim.x) * kClipThreads)
    acc += static_cast<double>(g[i]) * g[i];
  const double sum = block_sum(acc, sm);
  if (threadIdx.x == 0) work[blockIdx.x] = sum;
}
__global__ void __launch_bounds__(kClipThreads) norm_kernel(const double* work, int parts, double* norm_out) {
  __shared__ double sm[kClipThreads];
  double acc = 0;
  for (int i = threadIdx.x; i < parts; i += kClipThreads) acc += work[i];
  const double sum = block_sum(acc, sm);
  if (threadIdx.x == 0) *norm_out = sqrt(sum);
}
__global__ void clip_scale_kernel(float* g, int64_t n, double max_norm, const double* norm) {
  const double coef = max_norm / (*norm + 1e-6);
  if (!(coef < 1)) return;
  const float c = static_cast<float>(coef);
  for (int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; i < n; i += static_cast<int64_t>(gridDim.x) * blockDim.x) g[i] *= c;
}
}  // namespace

void adamw_step(const AdamWParams& o, int64_t step, float* params, float* m, float* v, const float* grads, const uint8_t* trainable, int64_t n,
                cudaStream_t s) {
  MISO_CHECK(n >= 0 && step >= 1, "cuda adamw_step: need n >= 0 and step >= 1 (got n ", n, ", step ", step, ")");
  if (n == 0) return;
  // Exactly host/nn/adamw.cpp's constants: double, then float.
  const double bc1 = 1 - std::pow(o.beta1, static_cast<double>(step));
  const double bc2 = 1 - std::pow(o.beta2, static_cast<double>(step));
  const float b1 = static_cast<float>(o.beta1), b2 = static_cast<float>(o.beta2);
  AdamWConsts k;
  k.decay = static_cast<float>(1 - o.lr * o.weight_decay);
  k.step_size = static_cast<float>(o.lr / bc1);
  k.bc2_sqrt = static_cast<float>(std::sqrt(bc2));
  k.one_minus_b1 = 1.f - b1;
  k.b2 = b2;
  k.one_minus_b2 = 1.f - b2;
  k.eps = static_cast<float>(o.eps);
  adamw_kernel<<<grid_for(n), kThreads, 0, s>>>(k, params, m, v, grads, trainable, n);
  MISO_CUDA_CHECK_LAUNCH("adamw_kernel");
}

int64_t clip_work_doubles(int64_t n) { return clip_blocks(n); }

void clip_grad_norm(float* grads, int64_t n, double max_norm, double* norm_out, double* work, cudaStream_t s) {
  MISO_CHECK(n >= 0 && norm_out != nullptr && work != nullptr, "cuda clip_grad_norm: need n >= 0 and device norm_out / work (got n ", n, ")");
  const int parts = clip_blocks(n);
  sumsq_partials_kernel<<<parts, kClipThreads, 0, s>>>(grads, n, work);
  MISO_CUDA_CHECK_LAUNCH("sumsq_partials_kernel");
  norm_kernel<<<1, kClipThreads, 0, s>>>(work, parts, norm_out);
  MISO_CUDA_CHECK_LAUNCH("norm_kernel");
  if (n == 0) return;
  clip_scale_kernel<<<grid_for(n), kThreads, 0, s>>>(grads, n, max_norm, norm_out);
  MISO_CUDA_CHECK_LAUNCH("clip_scale_kernel");
}

}  // namespace miso::cuda::train
