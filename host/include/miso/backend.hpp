// The hook through which the CUDA backend plugs into miso::solve from above (DESIGN.md "Arrows point
// down only"): host/ never includes cuda/; miso_cuda fills these slots when the program calls
// miso::cuda::register_backend() (an explicit call: static registrars in a static library are
// dropped by the linker). Header-only so that no host source file changes with the backend.
#pragma once

#include "miso/solve.hpp"

namespace miso {

//! What Backend::Cuda runs: the same arguments as miso::solve, already validated by it.
template <class S>
using CudaSolveFn = SolveResult<S> (*)(const ProblemBatch<S>&, const S* /*(B,K,H,NU)*/, int, const SolverOptions&, Mode,
                                       const Selection<S>&);

namespace detail {
template <class S>
inline CudaSolveFn<S>& cuda_solve_slot() {
  static CudaSolveFn<S> fn = nullptr;  // inline function: one slot per S across the whole program
  return fn;
}
}  // namespace detail

//! Installs the CUDA solve functions (called by miso::cuda::register_backend()).
inline void register_cuda_solve(CudaSolveFn<float> f, CudaSolveFn<double> d) {
  detail::cuda_solve_slot<float>() = f;
  detail::cuda_solve_slot<double>() = d;
}

//! The registered CUDA solve for S, or nullptr when no CUDA backend was registered.
template <class S>
inline CudaSolveFn<S> registered_cuda_solve() {
  return detail::cuda_solve_slot<S>();
}

}  // namespace miso
