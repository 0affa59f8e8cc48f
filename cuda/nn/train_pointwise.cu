// The pointwise layers on the GPU (cuda/nn/train_layers.h): exact-erf GELU, tanh, the elementwise
// products and sums, and the position embedding (its gradient a fixed-order column sum over the
// batch). Must match host/nn/layers.cpp and the position / tanh steps of host/nn/transformer.cpp;
// tested in tests/cuda/train_layers_test.cpp.
#include "cuda/nn/train_common.cuh"

namespace miso::cuda::train {

namespace {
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
}  // namespace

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

#define MISO_TRAIN_POINTWISE_INSTANTIATE(S)                                                 \
  template void gelu_forward<S>(S*, const S*, int64_t, cudaStream_t);                       \
  template void gelu_backward<S>(S*, const S*, const S*, int64_t, cudaStream_t);            \
  template void multiply<S>(S*, const S*, const S*, int64_t, cudaStream_t);                 \
  template void add_inplace<S>(S*, const S*, int64_t, cudaStream_t);                        \
  template void multiply_accumulate<S>(S*, const S*, const S*, int64_t, cudaStream_t);      \
  template void add_positions<S>(S*, const S*, S, int, int, int, cudaStream_t);             \
  template void positions_backward<S>(S*, const S*, S, int, int, int, GradientMode, cudaStream_t); \
  template void tanh_forward<S>(S*, int64_t, cudaStream_t);                                 \
  template void tanh_backward<S>(S*, const S*, const S*, int64_t, cudaStream_t);
MISO_TRAIN_POINTWISE_INSTANTIATE(float)
MISO_TRAIN_POINTWISE_INSTANTIATE(double)

}  // namespace miso::cuda::train
