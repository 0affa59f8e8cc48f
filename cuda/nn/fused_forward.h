// The Transformer forward on the GPU, eval mode (reference: nn::model_forward / transformer_forward
// in host/nn/, which tests/cuda/fused_forward_test.cpp holds this to, relative error <= 1e-4 in
// float32). DeviceModel holds the weights on the device (linear weights transposed for coalesced
// reads); model_forward runs the whole network for one (problem, member) in one block.
// g++-readable: no __global__ here.
#pragma once

#include <cuda_runtime_api.h>

#include "cuda/common/buffer.h"
#include "miso/nn/model.hpp"

namespace miso::cuda {

//! Kernel versions of the forward. fused_block_per_problem: grid (B, members), every layer of one
//! problem in one block, activations in shared memory, weights read from global memory (L2-resident).
enum class ForwardImpl { fused_block_per_problem };

inline constexpr int kForwardMaxLayers = 16;

//! Offsets (in floats, within one member) of every tensor of param_layout, for the kernel.
struct ForwardOffsets {
  int n_layer, T, C, NH, src_dim, OUT, output_tanh;
  long long enc_w, enc_b, pos, dec_w, dec_b;
  long long ln1[kForwardMaxLayers], qkv[kForwardMaxLayers], proj[kForwardMaxLayers], ln2[kForwardMaxLayers],
      fc[kForwardMaxLayers], mlp[kForwardMaxLayers];
  long long per_member;
};

struct DeviceModel {
  nn::TransformerConfig config;
  int members = 0;
  long long params_per_member = 0;
  ForwardOffsets offsets{};
  size_t smem_bytes = 0;
  DeviceBuffer<float> params;  //!< (members, params_per_member), param_layout offsets, linear weights as (IC, OC)
  int candidates() const { return config.K * members; }
};

//! Uploads (and re-lays out) a model's weights; the only allocation of the forward path.
DeviceModel upload_model(const nn::Model& model);

//! Bytes of shared memory one block of the fused forward needs for this configuration.
size_t fused_forward_smem_bytes(const nn::TransformerConfig& c);

//! out (B, T, members*K, out_dim) standardized outputs for src (B, T, src_dim) standardized
//! features, both device arrays (the layout of nn::model_forward). Asynchronous on stream.
void model_forward(const DeviceModel& m, const float* src, int B, float* out, cudaStream_t stream,
                   ForwardImpl impl = ForwardImpl::fused_block_per_problem);

}  // namespace miso::cuda
