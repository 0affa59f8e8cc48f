// outputs_to_candidates (cuda/nn/candidates.h): the re-layout and de-standardization of the
// network outputs; must equal host/nn/predictor.cpp's loop (up to float rounding of y*scale+mean).
#include "cuda/nn/candidates.h"

#include "cuda/common/check.h"
#include "miso/error.hpp"

namespace miso::cuda {
namespace {
//! Thread -> one output element (b, k, t, d) of cand; reads y (b, t, k, d).
__global__ void outputs_to_candidates_kernel(const float* __restrict__ y, int B, int H, int K, int nu, ControlScaler s,
                                             float* __restrict__ cand) {
  const long long i = static_cast<long long>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i >= static_cast<long long>(B) * K * H * nu) return;
  const int d = static_cast<int>(i % nu), t = static_cast<int>((i / nu) % H), k = static_cast<int>((i / (nu * H)) % K);
  const long long b = i / (static_cast<long long>(nu) * H * K);
  cand[i] = y[((b * H + t) * K + k) * nu + d] * s.scale[d] + s.mean[d];
}
}  // namespace

void outputs_to_candidates(const float* y, int B, int H, int K, int nu, const ControlScaler& s, float* cand,
                           cudaStream_t stream) {
  MISO_CHECK(nu >= 1 && nu <= kMaxControlDim, "outputs_to_candidates: nu must be in [1, ", kMaxControlDim, "]");
  const long long n = static_cast<long long>(B) * K * H * nu;
  if (n == 0) return;
  outputs_to_candidates_kernel<<<static_cast<unsigned>((n + 255) / 256), 256, 0, stream>>>(y, B, H, K, nu, s, cand);
  MISO_CUDA_CHECK_LAUNCH("outputs_to_candidates_kernel");
}

}  // namespace miso::cuda
