// Checked CUDA calls: every runtime call goes through MISO_CUDA_CHECK, which turns a failure into
// miso::Error naming the call, the CUDA error and the source line. Launches are followed by
// MISO_CUDA_CHECK_LAUNCH(name). g++-readable (runtime API header only).
#pragma once

#include <cuda_runtime_api.h>

#include "miso/error.hpp"

namespace miso::cuda::detail {
[[noreturn]] inline void throw_cuda_error(cudaError_t e, const char* call, const char* file, int line) {
  throw ::miso::Error(::miso::detail::concat("CUDA call ", call, " failed: ", cudaGetErrorName(e), " (",
                                             cudaGetErrorString(e), ") at ", file, ":", line));
}
}  // namespace miso::cuda::detail

#define MISO_CUDA_CHECK(call)                                                                     \
  do {                                                                                            \
    const cudaError_t miso_cuda_err_ = (call);                                                    \
    if (miso_cuda_err_ != cudaSuccess) ::miso::cuda::detail::throw_cuda_error(miso_cuda_err_, #call, __FILE__, __LINE__); \
  } while (0)

//! After a <<<...>>> launch: reports a bad configuration or an earlier asynchronous fault by name.
#define MISO_CUDA_CHECK_LAUNCH(kernel_name)                                                       \
  do {                                                                                            \
    const cudaError_t miso_cuda_err_ = cudaGetLastError();                                       \
    if (miso_cuda_err_ != cudaSuccess) ::miso::cuda::detail::throw_cuda_error(miso_cuda_err_, "launch of " kernel_name, __FILE__, __LINE__); \
  } while (0)
