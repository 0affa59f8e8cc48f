// From the network's standardized outputs to solver candidates on the device, so the MISO step has
// no host round trip: (B, H, K, nu) standardized -> (B, K, H, nu) physical, x * scale + mean per
// control dimension (the CPU reference is nn::Predictor's loop with destandardize in
// host/nn/predictor.cpp; tests/cuda/fused_forward_test.cpp compares them). g++-readable.
#pragma once

#include <cuda_runtime_api.h>

namespace miso::cuda {

inline constexpr int kMaxControlDim = 16;

//! Input-trajectory scaler as the kernel takes it (identity: scale 1, mean 0).
struct ControlScaler {
  float mean[kMaxControlDim];
  float scale[kMaxControlDim];
};

//! cand (B, K, H, nu) <- y (B, H, K, nu) * scale + mean; asynchronous on stream.
void outputs_to_candidates(const float* y, int B, int H, int K, int nu, const ControlScaler& s, float* cand,
                           cudaStream_t stream);

}  // namespace miso::cuda
