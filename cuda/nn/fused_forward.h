// The Transformer forward on the GPU, eval mode (reference: nn::model_forward / transformer_forward
// in host/nn/, which tests/cuda/fused_forward_test.cpp holds this to, relative error <= 1e-4 in
// float32). DeviceModel holds the weights on the device (linear weights transposed for coalesced
// reads); model_forward runs the whole network for one (problem, member) in one block, or, for large
// batches, layer by layer over the batch with cuBLAS (the training forward in eval mode).
// g++-readable: no __global__ here.
#pragma once

#include <cuda_runtime_api.h>

#include <memory>
#include <vector>

#include "cuda/common/buffer.h"
#include "miso/nn/model.hpp"

namespace miso::cuda {
namespace train {
template <class S>
class DeviceTransformer;
}

//! Kernel versions of the forward. fused_block_per_problem: grid (B, members), every layer of one
//! problem in one block, activations in shared memory, weights read from global memory (L2-resident).
//! layered_cublas: layer by layer over the whole batch (cuda/nn/transformer_train.h: cuBLAS GEMMs
//! plus kernels; the training forward in eval mode). On the H100 the fused kernel is the faster at
//! every measured B (1 .. 4096; bench/results/cuda_2026-12-14_h100_s3.md), so it is the default.
enum class ForwardImpl { fused_block_per_problem, layered_cublas };
const char* forward_impl_name(ForwardImpl impl);

inline constexpr int kForwardMaxLayers = 16;

//! Offsets (in floats, within one member) of every tensor, from nn::transformer_param_layout
//! (kernels/nn/transformer_layout.hpp), for the kernel.
struct ForwardOffsets {
  int n_layer, T, C, NH, src_dim, OUT, output_tanh;
  long long enc_w, enc_b, pos, dec_w, dec_b;
  long long ln1[kForwardMaxLayers], qkv[kForwardMaxLayers], proj[kForwardMaxLayers], ln2[kForwardMaxLayers],
      fc[kForwardMaxLayers], mlp[kForwardMaxLayers];
  long long per_member;
};

//! The fused kernel's block shape: threads per block and tokens per thread in its matrix products.
//! {0, 0}: by batch size, 512 x 8 while every block has a multiprocessor to itself (B <= SM count:
//! more warps hide the L2 latency of the weight reads; H100 B = 1: 231 vs 271 us), else 256 x 8
//! (blocks share multiprocessors; 512 x 8 at B = 1024: 1.84 vs 1.27 ms).
struct FusedBlockShape {
  int threads = 0, rows = 0;
};
//! The shapes the fused kernel is built for (benchmarks compare them: bench/cuda/cuda_bench.cpp).
std::vector<FusedBlockShape> fused_block_shapes();

struct DeviceModel {
  nn::TransformerConfig config;
  int members = 0;
  long long params_per_member = 0;
  ForwardOffsets offsets{};
  size_t smem_bytes = 0;
  DeviceBuffer<float> params;  //!< (members, params_per_member), param_layout offsets, linear weights as (IC, OC)
  //! The layered path's state: the weights in param_layout's own (torch) layout, the network
  //! (cuBLAS handle and activation arena, made at the first layered call and sized for the largest
  //! B seen) and an ensemble's staging.
  struct Layered {
    DeviceBuffer<float> params;  //!< (members, params_per_member), torch layout
    std::shared_ptr<train::DeviceTransformer<float>> net;
    DeviceBuffer<float> member_out;
  };
  std::shared_ptr<Layered> layered;
  FusedBlockShape fused_shape;  //!< {0, 0} (by batch size) or one of fused_block_shapes()
  int sm_count = 0;             //!< of the device it was uploaded to
  int candidates() const { return config.K * members; }
};

//! Uploads (and re-lays out) a model's weights; the only allocation of the forward path.
DeviceModel upload_model(const nn::Model& model);

//! Bytes of shared memory one block of the fused forward needs for this configuration.
size_t fused_forward_smem_bytes(const nn::TransformerConfig& c);

//! out (B, T, members*K, out_dim) standardized outputs for src (B, T, src_dim) standardized
//! features, both device arrays (the layout of nn::model_forward). Asynchronous on stream. The
//! layered path allocates its activations at its first call with a larger B than before: make that
//! call outside a CUDA-graph capture. Calls sharing one DeviceModel must not run concurrently.
void model_forward(const DeviceModel& m, const float* src, int B, float* out, cudaStream_t stream,
                   ForwardImpl impl = ForwardImpl::fused_block_per_problem);

}  // namespace miso::cuda
