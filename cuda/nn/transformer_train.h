// The multi-output Transformer's forward (train or eval mode) and backward on the GPU, for training
// and large-batch inference: host/nn/transformer.cpp's sequence of layers, each one the device twin in
// cuda/nn/train_layers.h (cuBLAS GEMMs + kernels), on the same flat parameter layout (param_layout,
// torch's (OC, IC) Linear weights; not the fused forward's transposed copy). Activations are kept
// for backward in one device arena sized for the largest batch seen (no allocation once sized).
// Tested against transformer_forward / transformer_backward in double and float in
// tests/cuda/train_test.cpp. g++-readable: no __global__ here.
#pragma once

#include <cuda_runtime_api.h>

#include <vector>

#include "cuda/common/buffer.h"
#include "cuda/nn/train_layers.h"
#include "host/nn/transformer.hpp"

namespace miso::cuda::train {

template <class S>
class DeviceTransformer {
 public:
  DeviceTransformer(const nn::TransformerConfig& config, cudaStream_t stream);

  //! out (B, T, K*out_dim) for src (B, T, src_dim), all device arrays; params (param_count) device.
  //! dropout == nullptr (or config.dropout == 0): eval mode. Keeps what backward needs.
  void forward(const S* params, const S* src, int B, S* out, const nn::DropoutRng* dropout = nullptr);
  //! Gradients of sum(dout * out) for the last forward: grads (param_count) per mode (ln_f's gradient
  //! is zero); dsrc (B, T, src_dim) += input gradient unless nullptr. All device arrays.
  void backward(const S* params, const S* dout, S* grads, nn::GradientMode mode, S* dsrc = nullptr);

  //! Later calls run on `stream` (the fused-forward API takes its stream per call).
  void set_stream(cudaStream_t stream) {
    blas_.set_stream(stream);
    stream_ = stream;
  }
  const nn::TransformerConfig& config() const { return c_; }
  cudaStream_t stream() const { return stream_; }

 private:
  struct Layer {
    S *ln1, *ln1_mean, *ln1_rstd, *qkv, *att, *att_mask, *atty, *proj_mask, *res1;
    S *ln2, *ln2_mean, *ln2_rstd, *fch, *fch_gelu, *mlp_mask, *res2;
  };
  void reserve(int B);

  nn::TransformerConfig c_;
  cudaStream_t stream_;
  Blas blas_;
  int capacity_ = -1, B_ = -1;
  bool training_ = false;
  DeviceBuffer<S> arena_;
  S *src_ = nullptr, *x0_ = nullptr, *out_ = nullptr;
  S *dx_ = nullptr, *dpre_ = nullptr, *dA_ = nullptr, *dB_ = nullptr, *dC_ = nullptr, *dqkv_ = nullptr, *ln_work_ = nullptr;
  std::vector<Layer> layers_;
};

extern template class DeviceTransformer<float>;
extern template class DeviceTransformer<double>;

}  // namespace miso::cuda::train
