// Device discovery for the CUDA backend; the launchers and kernels build on this.
#include "cuda/device_info.h"

#include <cuda_runtime_api.h>

namespace miso::cuda {

int visible_device_count() {
  int n = 0;
  if (cudaGetDeviceCount(&n) != cudaSuccess) {
    cudaGetLastError();  // clear the sticky "no device" error so later calls start clean
    return 0;
  }
  return n;
}

}  // namespace miso::cuda
