// The Transformer's layers on the GPU for training and large-batch inference: the device twins of
// host/nn/layers.hpp (same shapes, same row-major layouts, same GradientMode rules, same Philox dropout
// masks), with the GEMMs on cuBLAS and the rest in hand-written kernels. Every function is
// asynchronous on the stream it is given (cuBLAS calls on the Blas handle's stream). Instantiated for
// float and double (double: for tight agreement tests against the CPU in double).
// One file per layer kind: train_linear.cu (with Blas), train_layernorm.cu, train_attention.cu,
// train_pointwise.cu (GELU, tanh, elementwise, positions), train_dropout.cu, train_adamw.cu (AdamW,
// clipping); their shared launch helpers are in train_common.cuh. Every reduction runs in an order
// fixed by the sizes alone, so results repeat run to run. Tested against host/nn/layers.hpp on
// random inputs in tests/cuda/train_layers_test.cpp. g++-readable: no __global__ here.
#pragma once

#include <cuda_runtime_api.h>

#include <cstdint>

#include "host/nn/layers.hpp"  // GradientMode

namespace miso::cuda {

//! One cuBLAS handle bound to one stream (RAII). Default math mode (no TF32), so float GEMMs are
//! IEEE float products; pointer mode host.
class Blas {
 public:
  explicit Blas(cudaStream_t stream);
  Blas(const Blas&) = delete;
  Blas& operator=(const Blas&) = delete;
  ~Blas();
  void* handle() const { return handle_; }  //!< cublasHandle_t
  cudaStream_t stream() const { return stream_; }
  //! Rebinds the handle to another stream (work already queued stays on the old one).
  void set_stream(cudaStream_t stream);
  //! A device vector of at least n ones of type S (float or double), grown on demand and filled on
  //! this handle's stream: linear_backward's bias gradient is a GEMV of dout with it. Growing
  //! synchronizes the stream once (so not inside a stream capture); later calls reuse it.
  template <class S>
  const S* ones(int64_t n) const;

 private:
  void* handle_ = nullptr;
  cudaStream_t stream_ = nullptr;
  mutable void* ones_[2] = {nullptr, nullptr};  // float, double
  mutable int64_t ones_n_[2] = {0, 0};
};

namespace train {

using nn::GradientMode;

//! out (N, OC) = inp (N, IC) W^T + b; w (OC, IC) as torch's nn.Linear (the host layout, not the fused
//! forward's transposed one); b (OC) or nullptr.
template <class S>
void linear_forward(const Blas& blas, S* out, const S* inp, const S* w, const S* b, int N, int IC, int OC);
//! dinp (N, IC) += dout W (dinp may be nullptr); dw (OC, IC), db (OC) per mode (db may be nullptr).
template <class S>
void linear_backward(const Blas& blas, S* dinp, S* dw, S* db, const S* dout, const S* inp, const S* w, int N, int IC, int OC,
                     GradientMode mode);

//! LayerNorm without bias, eps 1e-5; caches mean (N), rstd (N).
template <class S>
void layernorm_forward(S* out, S* mean, S* rstd, const S* inp, const S* w, int N, int C, cudaStream_t s);
//! dinp (N, C) += input gradient; dw (C) per mode. work: device scratch of layernorm_backward_work(N, C)
//! elements (per-block partial sums of dw, then one fixed-order pass over them); nullptr works too
//! (dw then summed by ceil(C/32) blocks straight from the inputs: same determinism, much slower at
//! large N). Unused when mode is Ignore.
template <class S>
void layernorm_backward(S* dinp, S* dw, const S* dout, const S* inp, const S* w, const S* mean, const S* rstd, int N, int C,
                        GradientMode mode, cudaStream_t s, S* work = nullptr);
int64_t layernorm_backward_work(int N, int C);

//! Exact-erf GELU over n values; backward: dinp += gelu'(inp) * dout.
template <class S>
void gelu_forward(S* out, const S* inp, int64_t n, cudaStream_t s);
template <class S>
void gelu_backward(S* dinp, const S* inp, const S* dout, int64_t n, cudaStream_t s);

//! Non-causal multi-head attention core, as host/nn/layers.hpp: qkv (B, T, 3C), att (B, NH, T, T)
//! softmax probabilities (cached for backward), att_mask (B, NH, T, T) dropout multipliers or nullptr,
//! out (B, T, C). Limits (miso::Error beyond them): T <= 64 (the paper's horizons are <= 40), head
//! dimension C / NH <= 128, and the block's shared memory (q, k, v[, dout] and the T x T tiles) within the
//! device's opt-in limit (float always fits; double at T = 64, hd = 128 does not).
template <class S>
void attention_forward(S* out, S* att, const S* qkv, const S* att_mask, int B, int T, int C, int NH, cudaStream_t s);
//! dqkv (B, T, 3C) += gradient of out w.r.t. qkv.
template <class S>
void attention_backward(S* dqkv, const S* dout, const S* qkv, const S* att, const S* att_mask, int B, int T, int C, int NH,
                        cudaStream_t s);

//! The CPU's dropout multipliers bit for bit: mask[i] = 0 with probability p, else 1/(1-p), element
//! first + i of Philox stream (seed, stream, site) (host/nn/layers.cpp dropout_mask).
template <class S>
void dropout_mask(S* mask, int64_t n, double p, uint64_t seed, uint32_t stream, uint32_t site, int64_t first, cudaStream_t s);

//! Elementwise helpers: y = a * b; y += x; dinp += dout * mask.
template <class S>
void multiply(S* y, const S* a, const S* b, int64_t n, cudaStream_t s);
template <class S>
void add_inplace(S* y, const S* x, int64_t n, cudaStream_t s);
template <class S>
void multiply_accumulate(S* y, const S* a, const S* b, int64_t n, cudaStream_t s);

//! x (B, T, C) += scale * pos (T, C) for every b; backward: gpos (T, C) = scale * sum_b dx (b, T, C) per mode
//! (a fixed-order sum over b: deterministic).
template <class S>
void add_positions(S* x, const S* pos, S scale, int B, int T, int C, cudaStream_t s);
template <class S>
void positions_backward(S* gpos, const S* dx, S scale, int B, int T, int C, GradientMode mode, cudaStream_t s);

//! y = tanh(y) in place; backward: dpre = dout * (1 - out^2).
template <class S>
void tanh_forward(S* y, int64_t n, cudaStream_t s);
template <class S>
void tanh_backward(S* dpre, const S* dout, const S* out, int64_t n, cudaStream_t s);

//! torch.optim.AdamW's float arithmetic exactly as host/nn/adamw.cpp, for the n elements whose
//! trainable[i] != 0 (trainable (n) device bytes, or nullptr = all). step is the step number after
//! increment (1 on the first call).
struct AdamWParams {
  double lr = 3e-4, beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 1e-4;
};
void adamw_step(const AdamWParams& o, int64_t step, float* params, float* m, float* v, const float* grads,
                const uint8_t* trainable, int64_t n, cudaStream_t s);

//! torch.nn.utils.clip_grad_norm_ as host/nn/adamw.cpp: norm = sqrt(sum g^2) summed in double, and
//! grads *= float(max_norm / (norm + 1e-6)) when that is < 1, all on the device (no host sync);
//! the norm before clipping is written to *norm_out (one device double). The sum's order is fixed by
//! n alone, so it is the same run to run. work: device scratch of clip_work_doubles(n) doubles.
int64_t clip_work_doubles(int64_t n);
void clip_grad_norm(float* grads, int64_t n, double max_norm, double* norm_out, double* work, cudaStream_t s);

}  // namespace train
}  // namespace miso::cuda
