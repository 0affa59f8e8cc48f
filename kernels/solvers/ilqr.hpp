// One candidate's iLQR iterations on plain arrays, written once for both backends: the CPU solver
// (miso/solvers/ilqr.hpp: option checks, trust-region diagonals, scratch) and the GPU one-thread
// kernel (cuda/solvers/ilqr.cuh) call this very function. The math, term for term nuPlan's
// ILQRSolver, is written out in miso/solvers/ilqr.hpp.
#pragma once

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"
#include "kernels/common/small_matrix.hpp"
#include "kernels/solvers/rollout.hpp"

namespace miso::contract {

/*! q_tr (NX), r_tr (NU): the trust-region diagonals. u: (H,NU) the initial inputs in (forward-
 simulated from x0 first, replaced by the applied inputs), the final iterate's inputs out; x:
 ((H+1),NX) its states out; *cost its J. Scratch: K_all (H,NU,NX), kappa_all (H,NU), u_next (H,NU).
 Runs max(1, iterations) full iterations, or stops after the first one at which deadline.passed().
 Returns the iterations run. */
template <class Task, class S, class Deadline>
MISO_HD int ilqr_iterations(const typename Task::Params& p, const S* q_tr, const S* r_tr, int iterations,
                            const Deadline& deadline, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/,
                            S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost, S* K_all, S* kappa_all, S* u_next) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  using km::mm;
  using km::mtm;
  using km::mtv;
  using km::mv;

  // The iterate is always a forward simulation: clipping and the applied-rate rewrite go into u.
  *cost = rollout<Task, S>(p, x0, ref, u, u, x);
  if (iterations < 1) iterations = 1;
  int done = 0;
  while (done < iterations) {
    // LQR backward recursion about the current iterate (x, u).
    S lx[NX], lxx[NX * NX], lu[NU], luu[NU * NU], lux[NU * NX], A[NX * NX], B[NX * NU];
    S P[NX * NX], rho[NX];
    Task::template terminal_cost_derivatives<S>(p, x + H * NX, ref + H * NX, lx, lxx);
    for (int i = 0; i < NX * NX; ++i) P[i] = lxx[i] * S(0.5);
    for (int i = 0; i < NX; ++i) { P[i * NX + i] += q_tr[i]; rho[i] = lx[i] * S(0.5); }
    for (int k = H - 1; k >= 0; --k) {
      const S* xk = x + k * NX;
      const S* uk = u + k * NU;
      Task::template linearize<S>(p, xk, uk, A, B);
      Task::template stage_cost_derivatives<S>(p, k, xk, uk, ref + k * NX, lx, lu, lxx, luu, lux);
      S Q[NX * NX], R[NU * NU], N[NU * NX], q[NX], r[NU];
      for (int i = 0; i < NX * NX; ++i) Q[i] = lxx[i] * S(0.5);
      for (int i = 0; i < NU * NU; ++i) R[i] = luu[i] * S(0.5);
      for (int i = 0; i < NU * NX; ++i) N[i] = lux[i] * S(0.5);
      for (int i = 0; i < NX; ++i) q[i] = lx[i] * S(0.5);
      for (int j = 0; j < NU; ++j) r[j] = lu[j] * S(0.5);

      S BtP[NU * NX], M[NU * NU], Minv[NU * NU];
      mtm<NU, NX, NX, S>(B, P, BtP);
      mm<NU, NX, NU, S>(BtP, B, M);
      for (int i = 0; i < NU * NU; ++i) M[i] = R[i] + M[i];
      for (int j = 0; j < NU; ++j) M[j * NU + j] += r_tr[j];
      // nuPlan inverts M explicitly (np.linalg.inv); R_tr > 0 keeps it invertible for PSD P.
      km::inverse<NU, S>(M, Minv);
      // K = -Minv (BtP A + N), kappa = -Minv (r + B^T rho)
      S G[NU * NX], g[NU], Kk[NU * NX], kap[NU];
      mm<NU, NX, NX, S>(BtP, A, G);
      for (int i = 0; i < NU * NX; ++i) G[i] += N[i];
      mtv<NX, NU, S>(B, rho, g);
      for (int j = 0; j < NU; ++j) g[j] = r[j] + g[j];
      mm<NU, NU, NX, S>(Minv, G, Kk);
      mv<NU, NU, S>(Minv, g, kap);
      for (int i = 0; i < NU * NX; ++i) Kk[i] = -Kk[i];
      for (int j = 0; j < NU; ++j) kap[j] = -kap[j];
      S Acl[NX * NX];
      mm<NX, NU, NX, S>(B, Kk, Acl);
      for (int i = 0; i < NX * NX; ++i) Acl[i] = A[i] + Acl[i];

      // P <- Q + Q_tr + K^T R K + K^T R_tr K + Acl^T P Acl + K^T N + N^T K
      S RK[NU * NX], KtRK[NX * NX], PAcl[NX * NX], AclPAcl[NX * NX], KtN[NX * NX], NtK[NX * NX];
      mm<NU, NU, NX, S>(R, Kk, RK);
      mtm<NX, NU, NX, S>(Kk, RK, KtRK);
      mm<NX, NX, NX, S>(P, Acl, PAcl);
      mtm<NX, NX, NX, S>(Acl, PAcl, AclPAcl);
      mtm<NX, NU, NX, S>(Kk, N, KtN);
      mtm<NX, NU, NX, S>(N, Kk, NtK);
      // rho <- q + K^T (R kappa + r) + K^T R_tr kappa + N^T kappa + Acl^T P B kappa + Acl^T rho
      S Rk[NU], t1[NX], trk[NU], t2[NX], t3[NX], Bk[NX], PBk[NX], t4[NX], t5[NX];
      mv<NU, NU, S>(R, kap, Rk);
      for (int j = 0; j < NU; ++j) { Rk[j] = Rk[j] + r[j]; trk[j] = r_tr[j] * kap[j]; }
      mtv<NU, NX, S>(Kk, Rk, t1);
      mtv<NU, NX, S>(Kk, trk, t2);
      mtv<NU, NX, S>(N, kap, t3);
      mv<NX, NU, S>(B, kap, Bk);
      mv<NX, NX, S>(P, Bk, PBk);
      mtv<NX, NX, S>(Acl, PBk, t4);
      mtv<NX, NX, S>(Acl, rho, t5);
      for (int a = 0; a < NX; ++a)
        for (int b = 0; b < NX; ++b) {
          const int i = a * NX + b;
          S ktrk = S(0);
          for (int j = 0; j < NU; ++j) ktrk += Kk[j * NX + a] * r_tr[j] * Kk[j * NX + b];
          S v = Q[i] + (a == b ? q_tr[a] : S(0));
          P[i] = ((((v + KtRK[i]) + ktrk) + AclPAcl[i]) + KtN[i]) + NtK[i];
        }
      for (int i = 0; i < NX; ++i) rho[i] = ((((q[i] + t1[i]) + t2[i]) + t3[i]) + t4[i]) + t5[i];
      for (int i = 0; i < NU * NX; ++i) K_all[k * NU * NX + i] = Kk[i];
      for (int j = 0; j < NU; ++j) kappa_all[k * NU + j] = kap[j];
    }

    // Full-step policy update through the nonlinear model: the perturbed state is re-simulated
    // (with clipping), so u_next holds applied inputs and dz tracks the true deviation.
    S dz[NX], z_pert[NX], z_pert_next[NX];
    for (int i = 0; i < NX; ++i) dz[i] = S(0);
    for (int k = 0; k < H; ++k) {
      S du[NU], u_pert[NU];
      mv<NU, NX, S>(K_all + k * NU * NX, dz, du);
      for (int j = 0; j < NU; ++j) u_pert[j] = u[k * NU + j] + (du[j] + kappa_all[k * NU + j]);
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
    if (deadline.passed()) break;
  }
  return done;
}

}  // namespace miso::contract
