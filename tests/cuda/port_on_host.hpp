// The device box-DDP (cuda/solvers/boxddp.cuh, one thread's version) compiled as host code: the
// same operations in the same order as the GPU kernel, on the CPU. It separates the two sources of
// GPU-vs-CPU float differences in the parity tests: the host port vs Eigen (miso/solvers/boxddp.hpp)
// differ only in the summation order of the small matrix products; the GPU vs the host port only
// in the device's float sin/cos/tan/exp (a few ulps; both are built without FMA contraction:
// -fmad=false, -ffp-contract=off).
#pragma once

#ifdef MISO_DEV
#error "port_on_host.hpp must come before any cuda/solvers/*.cuh"
#endif
#define MISO_DEV inline
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunknown-pragmas"  // #pragma unroll is for nvcc
#endif
#include "cuda/solvers/boxddp.cuh"
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include <cstdint>
#include <vector>

#include "miso/options.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace miso::test {

template <class S>
struct PortResult {
  std::vector<S> u, x, cost;  //!< (B,K,H,NU), (B,K,H+1,NX), (B,K): every candidate refined from itself
  std::vector<int> iterations;
};

//! dev::boxddp_solve on the host for each of the B*K candidates (no deadline).
template <class S>
PortResult<S> port_boxddp(const ProblemBatch<S>& pb, const S* cands, int K, const SolverOptions& so) {
  PortResult<S> r;
  with_builtin_task(pb.task, [&](auto t) {
    using T = decltype(t);
    constexpr int NX = T::NX, NU = T::NU, H = T::H;
    const typename T::Params p{};
    const auto& b = so.boxddp;
    const cuda::dev::BoxDdpOpt o{b.iterations, b.max_linesearch_iter, b.not_improved_lim, b.pnqp_iter,
                                 b.linesearch_decay,  b.eps,  b.best_cost_eps};
    const size_t n = static_cast<size_t>(pb.B) * K;
    r.u.assign(cands, cands + n * H * NU);
    r.x.resize(n * (H + 1) * NX);
    r.cost.resize(n);
    r.iterations.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const size_t bi = i / K;
      r.iterations[i] = cuda::dev::boxddp_solve<T, S>(p, o, cuda::dev::Deadline{}, pb.x0.data() + bi * NX,
                                                       pb.reference.data() + bi * (H + 1) * NX, r.u.data() + i * H * NU,
                                                       r.x.data() + i * (H + 1) * NX, &r.cost[i]);
    }
  });
  return r;
}

}  // namespace miso::test
