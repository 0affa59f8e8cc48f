// The Transformer's layers on the GPU (cuda/nn/train_layers.h): cuBLAS GEMMs for the linears (and a
// GEMV with a ones vector for the bias gradient), hand-written kernels for the rest. Every reduction
// runs in an order fixed by the sizes alone, so results repeat run to run. Must match host/nn/layers.cpp,
// host/nn/adamw.cpp (AdamW bit for bit in float, under -fmad=false) and the position / tanh steps of
// host/nn/transformer.cpp; tested against them in tests/cuda/train_layers_test.cpp.
#include "cuda/nn/train_layers.h"

#include <cublas_v2.h>
#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "cuda/common/check.h"
#include "kernels/common/dropout.hpp"
#include "miso/error.hpp"

namespace miso::cuda {

namespace {
[[noreturn]] void throw_cublas_error(cublasStatus_t st, const char* call, const char* file, int line) {
  throw ::miso::Error(::miso::detail::concat("cuBLAS call ", call, " failed: ", cublasGetStatusName(st), " (",
                                             cublasGetStatusString(st), ") at ", file, ":", line));
}
}  // namespace

#define MISO_CUBLAS_CHECK(call)                                                                             \
  do {                                                                                                      \
    const cublasStatus_t miso_cublas_st_ = (call);                                                          \
    if (miso_cublas_st_ != CUBLAS_STATUS_SUCCESS) throw_cublas_error(miso_cublas_st_, #call, __FILE__, __LINE__); \
  } while (0)

namespace {

constexpr int kThreads = 256;

// Grid for a grid-stride loop over n elements (the cap keeps huge n legal; the loop covers the rest).
unsigned grid_for(int64_t n) { return static_cast<unsigned>(std::clamp<int64_t>((n + kThreads - 1) / kThreads, 1, 1 << 20)); }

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

template <class S> struct Fill { S* y; S v; __device__ void operator()(int64_t i) const { y[i] = v; } };
template <class S> struct AddBias { S* y; const S* b; int oc; __device__ void operator()(int64_t i) const { y[i] += b[i % oc]; } };
template <class S> struct Mul { S* y; const S* a; const S* b; __device__ void operator()(int64_t i) const { y[i] = a[i] * b[i]; } };
template <class S> struct AddTo { S* y; const S* x; __device__ void operator()(int64_t i) const { y[i] += x[i]; } };
template <class S> struct MulAcc { S* y; const S* a; const S* b; __device__ void operator()(int64_t i) const { y[i] += a[i] * b[i]; } };
template <class S> struct AddPos {
  S* x; const S* pos; S scale; int64_t tc;
  __device__ void operator()(int64_t i) const { x[i] += scale * pos[i % tc]; }
};
template <class S> struct Tanh { S* y; __device__ void operator()(int64_t i) const { y[i] = dev_tanh(y[i]); } };
template <class S> struct TanhBack {
  S* dpre; const S* dout; const S* out;
  __device__ void operator()(int64_t i) const { dpre[i] = dout[i] * (S(1) - out[i] * out[i]); }
};
// The CPU's expression order: 0.5 x (1 + erf(x / sqrt 2)); d = 0.5 (1 + erf) + x (1/sqrt(2 pi)) exp(-x^2/2).
template <class S> struct GeluFwd {
  S* out; const S* inp;
  __device__ void operator()(int64_t i) const {
    const S x = inp[i];
    out[i] = S(0.5) * x * (S(1) + dev_erf(x * S(0.70710678118654752440)));
  }
};
template <class S> struct GeluBack {
  S* dinp; const S* inp; const S* dout;
  __device__ void operator()(int64_t i) const {
    const S x = inp[i];
    const S d = S(0.5) * (S(1) + dev_erf(x * S(0.70710678118654752440))) + x * S(0.39894228040143267794) * dev_exp(S(-0.5) * x * x);
    dinp[i] += d * dout[i];
  }
};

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
template <class S> struct LnDw {  // dy * xhat, as the CPU's dw sum
  const S* dout; const S* inp; const S* mean; const S* rstd; int C;
  __device__ S operator()(int64_t r, int c) const { return dout[r * C + c] * (inp[r * C + c] - mean[r]) * rstd[r]; }
};

// ---- cuBLAS by type ----
cublasStatus_t gemm(cublasHandle_t h, cublasOperation_t ta, cublasOperation_t tb, int m, int n, int k, const float* alpha,
                    const float* A, int lda, const float* B, int ldb, const float* beta, float* C, int ldc) {
  return cublasSgemm(h, ta, tb, m, n, k, alpha, A, lda, B, ldb, beta, C, ldc);
}
cublasStatus_t gemm(cublasHandle_t h, cublasOperation_t ta, cublasOperation_t tb, int m, int n, int k, const double* alpha,
                    const double* A, int lda, const double* B, int ldb, const double* beta, double* C, int ldc) {
  return cublasDgemm(h, ta, tb, m, n, k, alpha, A, lda, B, ldb, beta, C, ldc);
}
cublasStatus_t gemv(cublasHandle_t h, int m, int n, const float* alpha, const float* A, int lda, const float* x, const float* beta, float* y) {
  return cublasSgemv(h, CUBLAS_OP_N, m, n, alpha, A, lda, x, 1, beta, y, 1);
}
cublasStatus_t gemv(cublasHandle_t h, int m, int n, const double* alpha, const double* A, int lda, const double* x, const double* beta,
                    double* y) {
  return cublasDgemv(h, CUBLAS_OP_N, m, n, alpha, A, lda, x, 1, beta, y, 1);
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
Blas::Blas(cudaStream_t stream) : stream_(stream) {
  cublasHandle_t h = nullptr;
  MISO_CUBLAS_CHECK(cublasCreate(&h));
  handle_ = h;
  try {
    MISO_CUBLAS_CHECK(cublasSetStream(h, stream));
    MISO_CUBLAS_CHECK(cublasSetMathMode(h, CUBLAS_DEFAULT_MATH));  // no TF32: float GEMMs stay IEEE float
    MISO_CUBLAS_CHECK(cublasSetPointerMode(h, CUBLAS_POINTER_MODE_HOST));
  } catch (...) {
    cublasDestroy(h);
    throw;
  }
}

void Blas::set_stream(cudaStream_t stream) {
  if (stream == stream_) return;
  MISO_CUBLAS_CHECK(cublasSetStream(static_cast<cublasHandle_t>(handle_), stream));
  stream_ = stream;
}

Blas::~Blas() {
  if (handle_) cublasDestroy(static_cast<cublasHandle_t>(handle_));  // destructor: errors cannot be reported
  for (void* p : ones_)
    if (p) cudaFree(p);
}

template <class S>
const S* Blas::ones(int64_t n) const {
  const int k = sizeof(S) == sizeof(double) ? 1 : 0;
  if (ones_n_[k] < n) {
    MISO_CUDA_CHECK(cudaStreamSynchronize(stream_));  // queued GEMVs may still read the old vector
    if (ones_[k]) MISO_CUDA_CHECK(cudaFree(ones_[k]));
    ones_[k] = nullptr;
    ones_n_[k] = 0;
    const int64_t cap = std::max<int64_t>(n, 4096);
    MISO_CUDA_CHECK(cudaMalloc(&ones_[k], static_cast<size_t>(cap) * sizeof(S)));
    for_each(cap, Fill<S>{static_cast<S*>(ones_[k]), S(1)}, stream_);
    MISO_CUDA_CHECK_LAUNCH("Blas::ones fill");
    ones_n_[k] = cap;
  }
  return static_cast<const S*>(ones_[k]);
}
template const float* Blas::ones<float>(int64_t) const;
template const double* Blas::ones<double>(int64_t) const;

namespace train {

// ---- linear: row-major arrays are the transposes of column-major ones, so out^T = W inp^T etc. ----
template <class S>
void linear_forward(const Blas& blas, S* out, const S* inp, const S* w, const S* b, int N, int IC, int OC) {
  MISO_CHECK(N >= 0 && IC > 0 && OC > 0, "cuda linear_forward: need N >= 0, IC > 0, OC > 0 (got N ", N, ", IC ", IC, ", OC ", OC, ")");
  if (N == 0) return;
  const auto h = static_cast<cublasHandle_t>(blas.handle());
  const S one = 1, zero = 0;
  // out^T (OC x N) = (W^T)^T (OC x IC) * inp^T (IC x N); W row-major is W^T column-major, ld IC.
  MISO_CUBLAS_CHECK(gemm(h, CUBLAS_OP_T, CUBLAS_OP_N, OC, N, IC, &one, w, IC, inp, IC, &zero, out, OC));
  if (b) {
    for_each(static_cast<int64_t>(N) * OC, AddBias<S>{out, b, OC}, blas.stream());
    MISO_CUDA_CHECK_LAUNCH("linear_forward bias");
  }
}

template <class S>
void linear_backward(const Blas& blas, S* dinp, S* dw, S* db, const S* dout, const S* inp, const S* w, int N, int IC, int OC,
                     GradientMode mode) {
  MISO_CHECK(N >= 0 && IC > 0 && OC > 0, "cuda linear_backward: need N >= 0, IC > 0, OC > 0 (got N ", N, ", IC ", IC, ", OC ", OC, ")");
  const auto h = static_cast<cublasHandle_t>(blas.handle());
  const S one = 1;
  // dinp^T (IC x N) += W^T (IC x OC) * dout^T (OC x N)
  if (dinp && N > 0) MISO_CUBLAS_CHECK(gemm(h, CUBLAS_OP_N, CUBLAS_OP_N, IC, N, OC, &one, w, IC, dout, OC, &one, dinp, IC));
  if (mode == GradientMode::Ignore) return;
  if (N == 0) {  // an empty sum: Overwrite leaves zeros, Accumulate nothing
    if (mode == GradientMode::Overwrite) {
      if (dw) MISO_CUDA_CHECK(cudaMemsetAsync(dw, 0, sizeof(S) * IC * OC, blas.stream()));
      if (db) MISO_CUDA_CHECK(cudaMemsetAsync(db, 0, sizeof(S) * OC, blas.stream()));
    }
    return;
  }
  const S beta = mode == GradientMode::Accumulate ? S(1) : S(0);  // beta 0: cuBLAS does not read dw / db
  // dW^T (IC x OC) (+)= inp^T (IC x N) * dout (N x OC)
  if (dw) MISO_CUBLAS_CHECK(gemm(h, CUBLAS_OP_N, CUBLAS_OP_T, IC, OC, N, &one, inp, IC, dout, OC, &beta, dw, IC));
  // db (OC) (+)= dout^T (OC x N) * ones (N)
  if (db) MISO_CUBLAS_CHECK(gemv(h, OC, N, &one, dout, OC, blas.ones<S>(N), &beta, db));
}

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

// ---- elementwise ----
template <class S>
void gelu_forward(S* out, const S* inp, int64_t n, cudaStream_t s) {
  elementwise("gelu_forward", n, GeluFwd<S>{out, inp}, s);
}
template <class S>
void gelu_backward(S* dinp, const S* inp, const S* dout, int64_t n, cudaStream_t s) {
  elementwise("gelu_backward", n, GeluBack<S>{dinp, inp, dout}, s);
}
template <class S>
void multiply(S* y, const S* a, const S* b, int64_t n, cudaStream_t s) {
  elementwise("multiply", n, Mul<S>{y, a, b}, s);
}
template <class S>
void add_inplace(S* y, const S* x, int64_t n, cudaStream_t s) {
  elementwise("add_inplace", n, AddTo<S>{y, x}, s);
}
template <class S>
void multiply_accumulate(S* y, const S* a, const S* b, int64_t n, cudaStream_t s) {
  elementwise("multiply_accumulate", n, MulAcc<S>{y, a, b}, s);
}
template <class S>
void tanh_forward(S* y, int64_t n, cudaStream_t s) {
  elementwise("tanh_forward", n, Tanh<S>{y}, s);
}
template <class S>
void tanh_backward(S* dpre, const S* dout, const S* out, int64_t n, cudaStream_t s) {
  elementwise("tanh_backward", n, TanhBack<S>{dpre, dout, out}, s);
}

// ---- positions ----
template <class S>
void add_positions(S* x, const S* pos, S scale, int B, int T, int C, cudaStream_t s) {
  MISO_CHECK(B >= 0 && T > 0 && C > 0, "cuda add_positions: need B >= 0, T > 0, C > 0 (got B ", B, ", T ", T, ", C ", C, ")");
  const int64_t tc = static_cast<int64_t>(T) * C;
  for_each(B * tc, AddPos<S>{x, pos, scale, tc}, s);
  MISO_CUDA_CHECK_LAUNCH("add_positions");
}
template <class S>
void positions_backward(S* gpos, const S* dx, S scale, int B, int T, int C, GradientMode mode, cudaStream_t s) {
  MISO_CHECK(B >= 0 && T > 0 && C > 0, "cuda positions_backward: need B >= 0, T > 0, C > 0 (got B ", B, ", T ", T, ", C ", C, ")");
  const int64_t tc = static_cast<int64_t>(T) * C;
  MISO_CHECK(tc <= (1LL << 30), "cuda positions_backward: T * C = ", tc, " too large");
  colsum(gpos, B, static_cast<int>(tc), RowsOf<S>{dx, tc}, scale, mode, s);  // (B, T*C): sum over b, then scale
  MISO_CUDA_CHECK_LAUNCH("positions_backward colsum_kernel");
}

// ---- dropout masks: thread per Philox counter, as the CPU's loop over j ----
template <class S>
__global__ void dropout_mask_kernel(S* mask, int64_t n, double p, S keep, PhiloxKey key, uint32_t stream, uint32_t site, int64_t first,
                                    int64_t j0, int64_t nj) {
  for (int64_t t = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; t < nj; t += static_cast<int64_t>(gridDim.x) * blockDim.x) {
    const int64_t j = j0 + t;
    S v[4];
    dropout_counter(key, stream, site, j, p, keep, v);
    for (int q = 0; q < 4; ++q) {
      const int64_t i = 4 * j + q - first;
      if (i >= 0 && i < n) mask[i] = v[q];
    }
  }
}

template <class S>
void dropout_mask(S* mask, int64_t n, double p, uint64_t seed, uint32_t stream, uint32_t site, int64_t first, cudaStream_t s) {
  MISO_CHECK(n >= 0 && first >= 0, "cuda dropout_mask: need n >= 0 and first >= 0 (got n ", n, ", first ", first, ")");
  MISO_CHECK(p >= 0 && p < 1, "cuda dropout_mask: probability ", p, " outside [0, 1)");
  if (n == 0) return;
  const S keep = S(1.0 / (1.0 - p));
  const PhiloxKey key{{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)}};
  const int64_t j0 = first / 4, nj = (first + n + 3) / 4 - j0;
  dropout_mask_kernel<<<grid_for(nj), kThreads, 0, s>>>(mask, n, p, keep, key, stream, site, first, j0, nj);
  MISO_CUDA_CHECK_LAUNCH("dropout_mask_kernel");
}

// ---- attention: one block per (b, h); that head's q, k, v (and dout) rows and its T x T tiles sit in
// shared memory. T x hd tiles have row stride hd + 1 so that threads walking rows j (q k^T, dout v^T)
// hit different banks; T x T tiles are read along rows or broadcast. ----
constexpr int kAttThreads = 256, kAttMaxT = 64, kAttMaxHd = 128;

template <class S>
size_t attention_forward_smem(int T, int hd) { return sizeof(S) * (3 * static_cast<size_t>(T) * (hd + 1) + static_cast<size_t>(T) * T); }
template <class S>
size_t attention_backward_smem(int T, int hd, bool mask) {
  return sizeof(S) * (4 * static_cast<size_t>(T) * (hd + 1) + (mask ? 3 : 2) * static_cast<size_t>(T) * T);
}

void check_attention(const char* what, int B, int T, int C, int NH) {
  MISO_CHECK(B >= 0 && T > 0 && C > 0 && NH > 0, what, ": need B >= 0 and T, C, NH > 0 (got B ", B, ", T ", T, ", C ", C, ", NH ", NH, ")");
  MISO_CHECK(C % NH == 0, what, ": C = ", C, " is not divisible by NH = ", NH);
  MISO_CHECK(T <= kAttMaxT, what, ": T = ", T, " above the kernel's limit of ", kAttMaxT, " tokens");
  MISO_CHECK(C / NH <= kAttMaxHd, what, ": head dimension C / NH = ", C / NH, " above the kernel's limit of ", kAttMaxHd);
}
// Opts the kernel in to more than the default 48 KiB of dynamic shared memory when it needs it.
template <class K>
void prepare_smem(K kernel, size_t bytes, const char* what, int T, int hd) {
  int dev = 0, optin = 0;
  MISO_CUDA_CHECK(cudaGetDevice(&dev));
  MISO_CUDA_CHECK(cudaDeviceGetAttribute(&optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, dev));
  MISO_CHECK(bytes <= static_cast<size_t>(optin), what, ": T = ", T, ", head dimension ", hd, " need ", bytes,
             " bytes of shared memory per block; the device allows ", optin);
  if (bytes > 48 * 1024) MISO_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, static_cast<int>(bytes)));
}

template <class S>
__global__ void __launch_bounds__(kAttThreads) attention_forward_kernel(S* out, S* att, const S* qkv, const S* mask, int T, int C, int NH,
                                                                        S scale) {
  extern __shared__ __align__(16) unsigned char att_smem[];
  const int hd = C / NH, hdp = hd + 1;
  const int bh = blockIdx.x, b = bh / NH, h = bh % NH;
  S* q = reinterpret_cast<S*>(att_smem);
  S* k = q + T * hdp;
  S* v = k + T * hdp;
  S* p = v + T * hdp;  // (T, T)
  const S* base = qkv + static_cast<int64_t>(b) * T * 3 * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int t = idx / hd, d = idx % hd;
    const S* row = base + static_cast<int64_t>(t) * 3 * C;
    q[t * hdp + d] = row[d];
    k[t * hdp + d] = row[C + d];
    v[t * hdp + d] = row[2 * C + d];
  }
  __syncthreads();
  for (int idx = threadIdx.x; idx < T * T; idx += blockDim.x) {
    const int i = idx / T, j = idx % T;
    S dot = 0;
    for (int d = 0; d < hd; ++d) dot += q[i * hdp + d] * k[j * hdp + d];
    p[idx] = dot * scale;
  }
  __syncthreads();
  // Softmax, one warp per row (the row max subtracted, as the CPU); att gets the probabilities, p the
  // masked ones that multiply v.
  const int lane = threadIdx.x % 32, warp = threadIdx.x / 32, nwarps = blockDim.x / 32;
  S* att_bh = att + static_cast<int64_t>(bh) * T * T;
  const S* m_bh = mask ? mask + static_cast<int64_t>(bh) * T * T : nullptr;
  for (int i = warp; i < T; i += nwarps) {
    S* row = p + i * T;
    S mx = row[0];
    for (int j = lane; j < T; j += 32) mx = row[j] > mx ? row[j] : mx;
    mx = warp_max(mx);
    S sum = 0;
    for (int j = lane; j < T; j += 32) {
      const S e = dev_exp(row[j] - mx);
      row[j] = e;
      sum += e;
    }
    sum = warp_sum(sum);
    for (int j = lane; j < T; j += 32) {
      const S pr = row[j] / sum;
      att_bh[i * T + j] = pr;
      row[j] = m_bh ? pr * m_bh[i * T + j] : pr;
    }
  }
  __syncthreads();
  S* ob = out + static_cast<int64_t>(b) * T * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int i = idx / hd, d = idx % hd;
    S y = 0;
    for (int j = 0; j < T; ++j) y += p[i * T + j] * v[j * hdp + d];
    ob[static_cast<int64_t>(i) * C + d] = y;
  }
}

template <class S>
__global__ void __launch_bounds__(kAttThreads) attention_backward_kernel(S* dqkv, const S* dout, const S* qkv, const S* att, const S* mask,
                                                                         int T, int C, int NH, S scale) {
  extern __shared__ __align__(16) unsigned char att_smem[];
  const int hd = C / NH, hdp = hd + 1;
  const int bh = blockIdx.x, b = bh / NH, h = bh % NH;
  S* q = reinterpret_cast<S*>(att_smem);
  S* k = q + T * hdp;
  S* v = k + T * hdp;
  S* dy = v + T * hdp;
  S* p = dy + T * hdp;  // (T, T) probabilities
  S* ds = p + T * T;    // (T, T) gradient w.r.t. the masked probabilities, then w.r.t. the scores
  S* mk = ds + T * T;   // (T, T) dropout multipliers, when mask
  const S* base = qkv + static_cast<int64_t>(b) * T * 3 * C + h * hd;
  const S* dyb = dout + static_cast<int64_t>(b) * T * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int t = idx / hd, d = idx % hd;
    const S* row = base + static_cast<int64_t>(t) * 3 * C;
    q[t * hdp + d] = row[d];
    k[t * hdp + d] = row[C + d];
    v[t * hdp + d] = row[2 * C + d];
    dy[t * hdp + d] = dyb[static_cast<int64_t>(t) * C + d];
  }
  const S* att_bh = att + static_cast<int64_t>(bh) * T * T;
  for (int idx = threadIdx.x; idx < T * T; idx += blockDim.x) {
    p[idx] = att_bh[idx];
    if (mask) mk[idx] = mask[static_cast<int64_t>(bh) * T * T + idx];
  }
  __syncthreads();
  // dP = dY V^T (then times the mask); dV += (P * M)^T dY. Independent: one phase.
  for (int idx = threadIdx.x; idx < T * T; idx += blockDim.x) {
    const int i = idx / T, j = idx % T;
    S dot = 0;
    for (int d = 0; d < hd; ++d) dot += dy[i * hdp + d] * v[j * hdp + d];
    ds[idx] = mask ? dot * mk[idx] : dot;
  }
  S* db = dqkv + static_cast<int64_t>(b) * T * 3 * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int j = idx / hd, d = idx % hd;
    S acc = 0;
    for (int i = 0; i < T; ++i) acc += (mask ? p[i * T + j] * mk[i * T + j] : p[i * T + j]) * dy[i * hdp + d];
    db[static_cast<int64_t>(j) * 3 * C + 2 * C + d] += acc;
  }
  __syncthreads();
  // Softmax backward per row: dS = P * (dP - sum_j dP P).
  const int lane = threadIdx.x % 32, warp = threadIdx.x / 32, nwarps = blockDim.x / 32;
  for (int i = warp; i < T; i += nwarps) {
    S dot = 0;
    for (int j = lane; j < T; j += 32) dot += ds[i * T + j] * p[i * T + j];
    dot = warp_sum(dot);
    for (int j = lane; j < T; j += 32) ds[i * T + j] = p[i * T + j] * (ds[i * T + j] - dot);
  }
  __syncthreads();
  // dQ += (dS K) scale; dK += (dS^T Q) scale.
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int i = idx / hd, d = idx % hd;
    S aq = 0, ak = 0;
    for (int j = 0; j < T; ++j) {
      aq += ds[i * T + j] * k[j * hdp + d];
      ak += ds[j * T + i] * q[j * hdp + d];
    }
    db[static_cast<int64_t>(i) * 3 * C + d] += aq * scale;
    db[static_cast<int64_t>(i) * 3 * C + C + d] += ak * scale;
  }
}

template <class S>
void attention_forward(S* out, S* att, const S* qkv, const S* att_mask, int B, int T, int C, int NH, cudaStream_t s) {
  check_attention("cuda attention_forward", B, T, C, NH);
  const int hd = C / NH;
  const size_t smem = attention_forward_smem<S>(T, hd);
  prepare_smem(attention_forward_kernel<S>, smem, "cuda attention_forward", T, hd);
  if (B == 0) return;
  const S scale = S(1) / std::sqrt(S(hd));  // the CPU's
  attention_forward_kernel<S><<<B * NH, kAttThreads, smem, s>>>(out, att, qkv, att_mask, T, C, NH, scale);
  MISO_CUDA_CHECK_LAUNCH("attention_forward_kernel");
}

template <class S>
void attention_backward(S* dqkv, const S* dout, const S* qkv, const S* att, const S* att_mask, int B, int T, int C, int NH, cudaStream_t s) {
  check_attention("cuda attention_backward", B, T, C, NH);
  const int hd = C / NH;
  const size_t smem = attention_backward_smem<S>(T, hd, att_mask != nullptr);
  prepare_smem(attention_backward_kernel<S>, smem, "cuda attention_backward", T, hd);
  if (B == 0) return;
  const S scale = S(1) / std::sqrt(S(hd));
  attention_backward_kernel<S><<<B * NH, kAttThreads, smem, s>>>(dqkv, dout, qkv, att, att_mask, T, C, NH, scale);
  MISO_CUDA_CHECK_LAUNCH("attention_backward_kernel");
}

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

#define MISO_TRAIN_LAYERS_INSTANTIATE(S)                                                                                      \
  template void linear_forward<S>(const Blas&, S*, const S*, const S*, const S*, int, int, int);                              \
  template void linear_backward<S>(const Blas&, S*, S*, S*, const S*, const S*, const S*, int, int, int, GradientMode);       \
  template void layernorm_forward<S>(S*, S*, S*, const S*, const S*, int, int, cudaStream_t);                                 \
  template void layernorm_backward<S>(S*, S*, const S*, const S*, const S*, const S*, const S*, int, int, GradientMode,        \
                                      cudaStream_t, S*);                                                                      \
  template void gelu_forward<S>(S*, const S*, int64_t, cudaStream_t);                                                         \
  template void gelu_backward<S>(S*, const S*, const S*, int64_t, cudaStream_t);                                              \
  template void attention_forward<S>(S*, S*, const S*, const S*, int, int, int, int, cudaStream_t);                          \
  template void attention_backward<S>(S*, const S*, const S*, const S*, const S*, int, int, int, int, cudaStream_t);         \
  template void dropout_mask<S>(S*, int64_t, double, uint64_t, uint32_t, uint32_t, int64_t, cudaStream_t);                    \
  template void multiply<S>(S*, const S*, const S*, int64_t, cudaStream_t);                                                   \
  template void add_inplace<S>(S*, const S*, int64_t, cudaStream_t);                                                          \
  template void multiply_accumulate<S>(S*, const S*, const S*, int64_t, cudaStream_t);                                        \
  template void add_positions<S>(S*, const S*, S, int, int, int, cudaStream_t);                                               \
  template void positions_backward<S>(S*, const S*, S, int, int, int, GradientMode, cudaStream_t);                            \
  template void tanh_forward<S>(S*, int64_t, cudaStream_t);                                                                   \
  template void tanh_backward<S>(S*, const S*, const S*, int64_t, cudaStream_t);
MISO_TRAIN_LAYERS_INSTANTIATE(float)
MISO_TRAIN_LAYERS_INSTANTIATE(double)

}  // namespace train
}  // namespace miso::cuda
