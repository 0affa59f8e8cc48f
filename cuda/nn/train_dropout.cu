// Dropout masks on the GPU (cuda/nn/train_layers.h): one thread per Philox counter, the CPU's
// multipliers bit for bit (kernels/common/dropout.hpp). Tested in tests/cuda/train_layers_test.cpp.
#include "cuda/nn/train_common.cuh"
#include "kernels/common/dropout.hpp"

namespace miso::cuda::train {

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

template void dropout_mask<float>(float*, int64_t, double, uint64_t, uint32_t, uint32_t, int64_t, cudaStream_t);
template void dropout_mask<double>(double*, int64_t, double, uint64_t, uint32_t, uint32_t, int64_t, cudaStream_t);

}  // namespace miso::cuda::train
