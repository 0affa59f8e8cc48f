// SolverOptions flattened into a POD that kernels take by value (no std::vector on the device).
// Filled on the host by make_device_options (cuda/solvers/solve.cu) with the CPU solvers'
// defaults and checks. g++-readable (the launchers fill it).
#pragma once

#include <stdint.h>

namespace miso::cuda::dev {

inline constexpr int kMaxDim = 16;  //!< NX and NU bound for the per-dimension option arrays

struct BoxDdpOpt {
  int iterations, max_linesearch_iter, not_improved_lim, pnqp_iter;
  double linesearch_decay, eps, best_cost_eps;
};
struct MppiOpt {
  int updates, samples;
  double sigma[kMaxDim];     //!< (NU) noise std per control
  double inv_var[kMaxDim];   //!< (NU) 1/sigma^2, 0 where sigma = 0
  double lambda;
  uint64_t seed;
};
struct CemOpt {
  int iterations, samples;
  int n_elite;               //!< contract::cem_elite_count(elite_fraction, samples)
  double momentum;
  double std0[kMaxDim];      //!< (NU) initial std per control
  uint64_t seed;
};
struct IlqrOpt {
  int iterations;
  double q_tr[kMaxDim];      //!< (NX) state trust-region diagonal
  double r_tr[kMaxDim];      //!< (NU) input trust-region diagonal
};
struct Options {
  int optimizer;             //!< miso::Optimizer as int
  BoxDdpOpt boxddp;
  MppiOpt mppi;
  IlqrOpt ilqr;
  CemOpt cem;
  uint64_t wall_ns;          //!< 0: no wall-clock budget
};

}  // namespace miso::cuda::dev
