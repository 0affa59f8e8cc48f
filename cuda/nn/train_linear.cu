// Linear layers on cuBLAS (cuda/nn/train_layers.h), and the Blas handle they run on: row-major
// arrays are the transposes of column-major ones, so out^T = W inp^T etc.; the bias gradient is a
// GEMV of dout with a ones vector. Must match host/nn/layers.cpp; tested in
// tests/cuda/train_layers_test.cpp.
#include <cublas_v2.h>

#include "cuda/nn/train_common.cuh"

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

template <class S> struct Fill { S* y; S v; __device__ void operator()(int64_t i) const { y[i] = v; } };
template <class S> struct AddBias { S* y; const S* b; int oc; __device__ void operator()(int64_t i) const { y[i] += b[i % oc]; } };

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

template void linear_forward<float>(const Blas&, float*, const float*, const float*, const float*, int, int, int);
template void linear_forward<double>(const Blas&, double*, const double*, const double*, const double*, int, int, int);
template void linear_backward<float>(const Blas&, float*, float*, float*, const float*, const float*, const float*, int, int, int,
                                     GradientMode);
template void linear_backward<double>(const Blas&, double*, double*, double*, const double*, const double*, const double*, int, int,
                                      int, GradientMode);

}  // namespace train
}  // namespace miso::cuda
