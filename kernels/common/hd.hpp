// The one place that spells __host__ __device__: kernels/ code compiles under g++ and nvcc alike.
#pragma once

#if defined(__CUDACC__)
#define MISO_HD __host__ __device__ inline
#else
#define MISO_HD inline
#endif
