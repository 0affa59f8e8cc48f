// Device-side pieces every GPU solver shares: the tiny row-major matrix products (kernels/common/small_matrix.hpp,
// the CPU's own), the rollout that defines a candidate's cost (kernels/solvers/rollout.hpp, the function
// host::rollout is), the device wall clock, and the POD views the kernels receive by value.
// nvcc only.
#pragma once

#include <stdint.h>

#include "kernels/common/math.hpp"
#include "kernels/common/small_matrix.hpp"
#include "kernels/solvers/rollout.hpp"

#ifndef MISO_DEV
#define MISO_DEV __device__ __forceinline__
#endif

namespace miso::cuda::dev {

using ::miso::km::inverse;
using ::miso::km::lu_solve;
using ::miso::km::mm;
using ::miso::km::mtm;
using ::miso::km::mtv;
using ::miso::km::mv;

//! Device wall clock in ns (%globaltimer); a deadline is read after each full iteration.
MISO_DEV uint64_t globaltimer_ns() {
  uint64_t t = 0;
#if defined(__CUDA_ARCH__)
  asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t));
#endif
  return t;
}
struct Deadline {
  uint64_t at = 0;
  bool active = false;
  MISO_DEV static Deadline after_ns(uint64_t ns) {
    Deadline d;
    if (ns > 0) { d.active = true; d.at = globaltimer_ns() + ns; }
    return d;
  }
  MISO_DEV bool passed() const { return active && globaltimer_ns() >= at; }
};

//! host::rollout and all_finite on the device: the same functions (kernels/solvers/rollout.hpp).
using ::miso::contract::all_finite;
using ::miso::contract::rollout;

}  // namespace miso::cuda::dev
