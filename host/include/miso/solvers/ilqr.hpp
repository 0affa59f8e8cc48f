// iLQR with a trust region on the host, for any task of kernels/tasks/task_concept.hpp: nuPlan's
// ILQRSolver (LQR backward recursion, full-step policy update with re-simulation) run as MISO's
// run_ilqr loop, no convergence exit (spec/reference.md §7.3). The iterations themselves are
// kernels/solvers/ilqr.hpp, which the GPU one-thread kernel runs too (plain unrolled arrays: 3x faster here
// than fixed-size Eigen products of size 5); this file checks the options and holds the
// scratch. tests/host/solvers/ilqr_test.cpp holds it to nuPlan's own iterates (fixtures/driving_ilqr.json) and
// to a dense KKT solve of LQ problems.
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <vector>

#include "miso/solvers/common.hpp"
#include "kernels/solvers/ilqr.hpp"
#include "miso/error.hpp"
#include "miso/options.hpp"

namespace miso::host {

namespace ilqr_detail {

//! The diagonal of a trust-region weight matrix: the given entries, or all ones where empty
//! (nuPlan's ilqr_tracker.yaml). The length was checked by miso::validate(IlqrOptions).
template <class S, int N>
Eigen::Matrix<S, N, 1> trust_region_diagonal(const std::vector<double>& w) {
  Eigen::Matrix<S, N, 1> d;
  for (int i = 0; i < N; ++i) d(i) = w.empty() ? S(1) : S(w[i]);
  return d;
}

}  // namespace ilqr_detail

/*! One iLQR solve of one candidate.

 The value function is V(dz) = dz^T P dz + 2 rho^T dz, i.e. the task's cost enters through half its
 gradient and half its Hessian: Q = lxx/2, R = luu/2, N = lux/2 (cross term), q = lx/2, r = lu/2.
 For nuPlan's cost (no 1/2 factor) these are exactly its Q, R, Q e and R u. Per step, with the
 trust-region weights Q_tr, R_tr (diagonal, from opt):
   M = R + R_tr + B^T P B,  K = -M^-1 (B^T P A + N),  kappa = -M^-1 (r + B^T rho),  A_cl = A + B K,
   P   <- Q + Q_tr + K^T R K + K^T R_tr K + A_cl^T P A_cl + K^T N + N^T K,
   rho <- q + K^T (R kappa + r) + K^T R_tr kappa + N^T kappa + A_cl^T P B kappa + A_cl^T rho,
 from P = lxx_H/2 + Q_tr, rho = lx_H/2 at the end. With N = 0 this is nuPlan's recursion term for term.

 u: (H,NU) the initial inputs in, forward-simulated from x0 first (replaced by the applied inputs);
 the final iterate's inputs out. x: ((H+1),NX) its states out. *cost: J of the returned iterate.
 Runs max(1, opt.iterations) full iterations, or stops earlier once ctx.deadline has passed (read
 after each full iteration). Returns the number of iterations run. No state is shared between
 calls, so candidates can be solved concurrently and each result equals a solve on its own.
*/
template <class Task, class S>
int ilqr_solve(const typename Task::Params& p, const miso::IlqrOptions& opt, const CandidateContext& ctx,
               const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  MISO_CHECK(x0 && ref && u && x && cost, "ilqr_solve: null pointer argument");
  {
    miso::IlqrOptions checked = opt;  // the trust regions as miso::validate checks them; this solver runs
    checked.iterations = std::max(1, opt.iterations);  // max(1, iterations), so 0 is accepted here
    miso::validate(checked, NX, NU);
  }
  const Eigen::Matrix<S, NX, 1> q_tr = ilqr_detail::trust_region_diagonal<S, NX>(opt.state_trust_region);
  const Eigen::Matrix<S, NU, 1> r_tr = ilqr_detail::trust_region_diagonal<S, NU>(opt.input_trust_region);
  // The policy (K_k, kappa_k per step, row-major) and the next inputs: a few KB, on the stack.
  S K_all[H * NU * NX], kappa_all[H * NU], u_next[H * NU];
  return contract::ilqr_iterations<Task, S>(p, q_tr.data(), r_tr.data(), opt.iterations, ctx.deadline, x0, ref, u, x,
                                            cost, K_all, kappa_all, u_next);
}

}  // namespace miso::host
