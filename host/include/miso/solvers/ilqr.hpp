// iLQR with a trust region on the host, for any task of kernels/tasks/task_concept.hpp: nuPlan's
// ILQRSolver (LQR backward recursion, full-step policy update with re-simulation) run as MISO's
// run_ilqr loop, no convergence exit (spec/reference.md §7.3). This is the CPU reference a CUDA iLQR
// must agree with; tests/host/solvers/ilqr_test.cpp holds it to nuPlan's own iterates
// (fixtures/driving_ilqr.json) and to a dense KKT solve of LQ problems.
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <vector>

#include "miso/solvers/common.hpp"
#include "kernels/common/math.hpp"
#include "miso/error.hpp"
#include "miso/options.hpp"

namespace miso::host {

namespace ilqr_detail {

//! A row-major R x C Eigen matrix over the task's flat arrays (a column vector is stored the same
//! either way, and Eigen only accepts it as column-major).
template <class S, int R, int C>
using RowMajorMat = Eigen::Matrix<S, R, C, (C == 1 && R != 1) ? Eigen::ColMajor : Eigen::RowMajor>;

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
  using MatXX = Eigen::Matrix<S, NX, NX>;
  using MatUU = Eigen::Matrix<S, NU, NU>;
  using MatUX = Eigen::Matrix<S, NU, NX>;
  using MatXU = Eigen::Matrix<S, NX, NU>;
  using VecX = Eigen::Matrix<S, NX, 1>;
  using VecU = Eigen::Matrix<S, NU, 1>;
  using ilqr_detail::RowMajorMat;

  MISO_CHECK(x0 && ref && u && x && cost, "ilqr_solve: null pointer argument");
  {
    miso::IlqrOptions checked = opt;  // the trust regions as miso::validate checks them; this solver runs
    checked.iterations = std::max(1, opt.iterations);  // max(1, iterations), so 0 is accepted here
    miso::validate(checked, NX, NU);
  }
  const VecX q_tr = ilqr_detail::trust_region_diagonal<S, NX>(opt.state_trust_region);
  const VecU r_tr = ilqr_detail::trust_region_diagonal<S, NU>(opt.input_trust_region);
  const MatXX Q_tr = q_tr.asDiagonal();
  const MatUU R_tr = r_tr.asDiagonal();

  // One allocation carved into the policy (K_k, kappa_k per step, row-major) and the next inputs.
  std::vector<S> work(static_cast<size_t>(H) * (NU * NX + NU + NU));
  S* K_all = work.data();                    // (H,NU,NX)
  S* kappa_all = K_all + H * NU * NX;        // (H,NU)
  S* u_next = kappa_all + H * NU;            // (H,NU)

  // The iterate is always a forward simulation: clipping and the applied-rate rewrite go into u.
  *cost = rollout<Task, S>(p, x0, ref, u, u, x);

  const int iterations = std::max(1, opt.iterations);
  int done = 0;
  while (done < iterations) {
    // LQR backward recursion about the current iterate (x, u).
    S lx[NX], lxx[NX * NX], lu[NU], luu[NU * NU], lux[NU * NX], A_raw[NX * NX], B_raw[NX * NU];
    Task::template terminal_cost_derivatives<S>(p, x + H * NX, ref + H * NX, lx, lxx);
    MatXX P = MatXX(Eigen::Map<const RowMajorMat<S, NX, NX>>(lxx)) * S(0.5) + Q_tr;
    VecX rho = Eigen::Map<const VecX>(lx) * S(0.5);
    for (int k = H - 1; k >= 0; --k) {
      const S* xk = x + k * NX;
      const S* uk = u + k * NU;
      Task::template linearize<S>(p, xk, uk, A_raw, B_raw);
      Task::template stage_cost_derivatives<S>(p, k, xk, uk, ref + k * NX, lx, lu, lxx, luu, lux);
      const MatXX A = Eigen::Map<const RowMajorMat<S, NX, NX>>(A_raw);
      const MatXU B = Eigen::Map<const RowMajorMat<S, NX, NU>>(B_raw);
      const MatXX Q = MatXX(Eigen::Map<const RowMajorMat<S, NX, NX>>(lxx)) * S(0.5);
      const MatUU R = MatUU(Eigen::Map<const RowMajorMat<S, NU, NU>>(luu)) * S(0.5);
      const MatUX N = MatUX(Eigen::Map<const RowMajorMat<S, NU, NX>>(lux)) * S(0.5);
      const VecX q = Eigen::Map<const VecX>(lx) * S(0.5);
      const VecU r = Eigen::Map<const VecU>(lu) * S(0.5);

      const MatUX BtP = B.transpose() * P;
      const MatUU M = R + R_tr + BtP * B;
      // nuPlan inverts M explicitly (np.linalg.inv); R_tr > 0 keeps it invertible for PSD P.
      const MatUU M_inv = M.inverse();
      const MatUX K = -M_inv * (BtP * A + N);
      const VecU kappa = -M_inv * (r + B.transpose() * rho);
      const MatXX A_cl = A + B * K;
      const MatXX P_prior = Q + Q_tr + K.transpose() * R * K + K.transpose() * R_tr * K +
                            A_cl.transpose() * P * A_cl + K.transpose() * N + N.transpose() * K;
      const VecX rho_prior = q + K.transpose() * (R * kappa + r) + K.transpose() * R_tr * kappa +
                             N.transpose() * kappa + A_cl.transpose() * P * B * kappa + A_cl.transpose() * rho;
      P = P_prior;
      rho = rho_prior;
      Eigen::Map<RowMajorMat<S, NU, NX>>(K_all + k * NU * NX) = K;
      Eigen::Map<VecU>(kappa_all + k * NU) = kappa;
    }

    // Full-step policy update through the nonlinear model: the perturbed state is re-simulated
    // (with clipping), so u_next holds applied inputs and dz tracks the true deviation.
    S dz[NX], z_pert[NX], z_pert_next[NX];
    for (int i = 0; i < NX; ++i) dz[i] = S(0);
    for (int k = 0; k < H; ++k) {
      const VecU du = Eigen::Map<const RowMajorMat<S, NU, NX>>(K_all + k * NU * NX) * Eigen::Map<const VecX>(dz) +
                      Eigen::Map<const VecU>(kappa_all + k * NU);
      S u_pert[NU];
      for (int j = 0; j < NU; ++j) u_pert[j] = u[k * NU + j] + du(j);
      for (int i = 0; i < NX; ++i) {
        z_pert[i] = x[k * NX + i] + dz[i];
        if (Task::is_angle(i)) z_pert[i] = km::wrap_angle(z_pert[i]);
      }
      Task::template step<S>(p, z_pert, u_pert, z_pert_next, u_next + k * NU);
      Task::template state_diff<S>(p, z_pert_next, x + (k + 1) * NX, dz);
    }

    // The new iterate is the clean forward simulation of the new inputs from x0 (as nuPlan's
    // _run_forward_dynamics), not the perturbed states above, which differ by rounding.
    *cost = rollout<Task, S>(p, x0, ref, u_next, u, x);
    ++done;
    if (ctx.deadline.passed()) break;
  }
  return done;
}

}  // namespace miso::host
