// iLQR with trust region for one candidate on the device, one thread: a port of
// miso/solvers/ilqr.hpp (the reference; tests/cuda/solvers_test.cpp compares the two). Same
// recursion, term for term (see the reference's comment for the math); plain arrays. nvcc only.
#pragma once

#include "cuda/solvers/device_common.cuh"
#include "cuda/solvers/device_options.h"

namespace miso::cuda::dev {

template <class Task, class S>
MISO_DEV int ilqr_solve(const typename Task::Params& p, const IlqrOpt& opt, const Deadline& deadline, const S* x0 /*(NX)*/,
                        const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  S q_tr[NX], r_tr[NU];
  for (int i = 0; i < NX; ++i) q_tr[i] = S(opt.q_tr[i]);
  for (int j = 0; j < NU; ++j) r_tr[j] = S(opt.r_tr[j]);
  S K_all[H * NU * NX], kappa_all[H * NU], u_next[H * NU];

  *cost = rollout<Task, S>(p, x0, ref, u, u, x);
  const int iterations = opt.iterations > 1 ? opt.iterations : 1;
  int done = 0;
  while (done < iterations) {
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
      inverse<NU, S>(M, Minv);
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
      for (int i = 0; i < NX * NX; ++i) {
        const int a = i / NX, b = i % NX;
        S ktrk = S(0);
        for (int j = 0; j < NU; ++j) ktrk += Kk[j * NX + a] * r_tr[j] * Kk[j * NX + b];
        S v = Q[i] + (a == b ? q_tr[a] : S(0));
        P[i] = ((((v + KtRK[i]) + ktrk) + AclPAcl[i]) + KtN[i]) + NtK[i];
      }
      for (int i = 0; i < NX; ++i) rho[i] = ((((q[i] + t1[i]) + t2[i]) + t3[i]) + t4[i]) + t5[i];
      for (int i = 0; i < NU * NX; ++i) K_all[k * NU * NX + i] = Kk[i];
      for (int j = 0; j < NU; ++j) kappa_all[k * NU + j] = kap[j];
    }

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
    *cost = rollout<Task, S>(p, x0, ref, u_next, u, x);
    ++done;
    if (deadline.passed()) break;
  }
  return done;
}

}  // namespace miso::cuda::dev

namespace miso::cuda::dev {

//! Shared memory of one warp's iLQR (S elements), see ilqr_solve_warp.
template <class Task, class S>
struct IlqrWarpSmem {
  static constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  static constexpr int kLin = NX * NX + NX * NU;                          // A | B
  static constexpr int kDer = NX + NU + NX * NX + NU * NU + NU * NX;      // lx | lu | lxx | luu | lux
  static constexpr int lin = 0, der = lin + H * kLin, K = der + H * kDer, kappa = K + H * NU * NX, x = kappa + H * NU,
                       u = x + (H + 1) * NX, u_next = u + H * NU, P = u_next + H * NU, rho = P + 2 * NX * NX,
                       BtP = rho + 2 * NX, M = BtP + NU * NX, G = M + NU * NU, g = G + NU * NX, Acl = g + NU,
                       PAcl = Acl + NX * NX, PBk = PAcl + NX * NX, total = PBk + NX;
  static constexpr size_t bytes = sizeof(S) * total;
};

/*! iLQR for one candidate by one warp (the same iterates as ilqr_solve, up to the summation order).
 Lane -> data: the linearization and cost derivatives of step t go to lane t mod 32 (parallel over
 the horizon); in the backward recursion lane l owns elements l, l+32, ... of each small matrix
 product, with __syncwarp between dependent products; the two rollouts of an iteration are
 serial and run on lane 0. Shared memory (per warp): IlqrWarpSmem. u, x: the warp's (H,NU) /
 ((H+1),NX) arrays in shared memory (u holds the initial inputs on entry); *cost written by every lane.
*/
template <class Task, class S>
MISO_DEV int ilqr_solve_warp(const typename Task::Params& p, const IlqrOpt& opt, const Deadline& deadline, const S* x0 /*(NX)*/,
                             const S* ref /*((H+1),NX)*/, S* sm, S* cost, int lane) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  using L = IlqrWarpSmem<Task, S>;
  S* x = sm + L::x;
  S* u = sm + L::u;
  S* u_next = sm + L::u_next;
  S J = S(0);
  if (lane == 0) J = rollout<Task, S>(p, x0, ref, u, u, x);
  __syncwarp();
  const int iterations = opt.iterations > 1 ? opt.iterations : 1;
  int done = 0;
  while (done < iterations) {
    // Linearize every step in parallel over lanes.
    for (int t = lane; t <= H; t += 32) {
      S* d = sm + L::der + (t < H ? t : H - 1) * L::kDer;
      if (t < H) {
        S* lin = sm + L::lin + t * L::kLin;
        Task::template linearize<S>(p, x + t * NX, u + t * NU, lin, lin + NX * NX);
        Task::template stage_cost_derivatives<S>(p, t, x + t * NX, u + t * NU, ref + t * NX, d, d + NX, d + NX + NU,
                                                 d + NX + NU + NX * NX, d + NX + NU + NX * NX + NU * NU);
      } else {  // terminal: P and rho of the recursion's start, into buffer 0
        S lx[NX], lxx[NX * NX];
        Task::template terminal_cost_derivatives<S>(p, x + H * NX, ref + H * NX, lx, lxx);
        for (int i = 0; i < NX * NX; ++i) sm[L::P + i] = lxx[i] * S(0.5) + (i / NX == i % NX ? S(opt.q_tr[i / NX]) : S(0));
        for (int i = 0; i < NX; ++i) sm[L::rho + i] = lx[i] * S(0.5);
      }
    }
    __syncwarp();
    int cur = 0;
    for (int k = H - 1; k >= 0; --k) {
      const S* A = sm + L::lin + k * L::kLin;
      const S* B = A + NX * NX;
      const S* lx = sm + L::der + k * L::kDer;
      const S* lu = lx + NX;
      const S* lxx = lu + NU;
      const S* luu = lxx + NX * NX;
      const S* lux = luu + NU * NU;
      const S* P = sm + L::P + cur * NX * NX;
      const S* rho = sm + L::rho + cur * NX;
      S* BtP = sm + L::BtP;
      for (int e = lane; e < NU * NX; e += 32) {
      if (e < NU * NX) {  // BtP = B^T P
        const int r = e / NX, c = e % NX;
        S s = S(0);
        for (int i = 0; i < NX; ++i) s += B[i * NU + r] * P[i * NX + c];
        BtP[e] = s;
      }
      }
      __syncwarp();
      // M = R + R_tr + BtP B | G = BtP A + N | g = r + B^T rho
      for (int e = lane; e < NU * NU + NU * NX + NU; e += 32) {
      if (e < NU * NU) {
        const int r = e / NU, c = e % NU;
        S s = S(0);
        for (int i = 0; i < NX; ++i) s += BtP[r * NX + i] * B[i * NU + c];
        sm[L::M + e] = luu[e] * S(0.5) + s + (r == c ? S(opt.r_tr[r]) : S(0));
      } else if (e < NU * NU + NU * NX) {
        const int f = e - NU * NU, r = f / NX, c = f % NX;
        S s = S(0);
        for (int i = 0; i < NX; ++i) s += BtP[r * NX + i] * A[i * NX + c];
        sm[L::G + f] = s + lux[f] * S(0.5);
      } else {
        const int r = e - NU * NU - NU * NX;
        S s = S(0);
        for (int i = 0; i < NX; ++i) s += B[i * NU + r] * rho[i];
        sm[L::g + r] = lu[r] * S(0.5) + s;
      }
      }
      __syncwarp();
      // K = -M^-1 G, kappa = -M^-1 g (every e inverts M, which is NU x NU).
      S Minv[NU * NU];
      inverse<NU, S>(sm + L::M, Minv);
      S* Kk = sm + L::K + k * NU * NX;
      S* kap = sm + L::kappa + k * NU;
      for (int e = lane; e < NU * NX + NU; e += 32) {
      if (e < NU * NX) {
        const int r = e / NX, c = e % NX;
        S s = S(0);
        for (int j = 0; j < NU; ++j) s += Minv[r * NU + j] * sm[L::G + j * NX + c];
        Kk[e] = -s;
      } else {
        const int r = e - NU * NX;
        S s = S(0);
        for (int j = 0; j < NU; ++j) s += Minv[r * NU + j] * sm[L::g + j];
        kap[r] = -s;
      }
      }
      __syncwarp();
      S* Acl = sm + L::Acl;
      for (int e = lane; e < NX * NX; e += 32) {
      if (e < NX * NX) {  // Acl = A + B K
        const int r = e / NX, c = e % NX;
        S s = S(0);
        for (int j = 0; j < NU; ++j) s += B[r * NU + j] * Kk[j * NX + c];
        Acl[e] = A[e] + s;
      }
      }
      __syncwarp();
      for (int e = lane; e < NX * NX + NX; e += 32) {
      if (e < NX * NX) {  // PAcl = P Acl
        const int r = e / NX, c = e % NX;
        S s = S(0);
        for (int i = 0; i < NX; ++i) s += P[r * NX + i] * Acl[i * NX + c];
        sm[L::PAcl + e] = s;
      } else {  // PBk = P B kappa
        const int r = e - NX * NX;
        S s = S(0);
        for (int i = 0; i < NX; ++i) {
          S bk = S(0);
          for (int j = 0; j < NU; ++j) bk += B[i * NU + j] * kap[j];
          s += P[r * NX + i] * bk;
        }
        sm[L::PBk + r] = s;
      }
      }
      __syncwarp();
      S* Pn = sm + L::P + (1 - cur) * NX * NX;
      S* rhon = sm + L::rho + (1 - cur) * NX;
      for (int e = lane; e < NX * NX + NX; e += 32) {
      if (e < NX * NX) {
        // P' = Q + Q_tr + K^T R K + K^T R_tr K + Acl^T P Acl + K^T N + N^T K
        const int a = e / NX, b = e % NX;
        S ktrk = S(0), ktrtk = S(0), aclpacl = S(0), ktn = S(0), ntk = S(0);
        for (int j = 0; j < NU; ++j) {
          for (int l = 0; l < NU; ++l) ktrk += Kk[j * NX + a] * (luu[j * NU + l] * S(0.5)) * Kk[l * NX + b];
          ktrtk += Kk[j * NX + a] * S(opt.r_tr[j]) * Kk[j * NX + b];
          ktn += Kk[j * NX + a] * (lux[j * NX + b] * S(0.5));
          ntk += (lux[j * NX + a] * S(0.5)) * Kk[j * NX + b];
        }
        for (int i = 0; i < NX; ++i) aclpacl += Acl[i * NX + a] * sm[L::PAcl + i * NX + b];
        const S v = lxx[e] * S(0.5) + (a == b ? S(opt.q_tr[a]) : S(0));
        Pn[e] = ((((v + ktrk) + ktrtk) + aclpacl) + ktn) + ntk;
      } else {
        // rho' = q + K^T (R kappa + r) + K^T R_tr kappa + N^T kappa + Acl^T P B kappa + Acl^T rho
        const int a = e - NX * NX;
        S t1 = S(0), t2 = S(0), t3 = S(0), t4 = S(0), t5 = S(0);
        for (int j = 0; j < NU; ++j) {
          S rk = S(0);
          for (int l = 0; l < NU; ++l) rk += (luu[j * NU + l] * S(0.5)) * kap[l];
          t1 += Kk[j * NX + a] * (rk + lu[j] * S(0.5));
          t2 += Kk[j * NX + a] * (S(opt.r_tr[j]) * kap[j]);
          t3 += (lux[j * NX + a] * S(0.5)) * kap[j];
        }
        for (int i = 0; i < NX; ++i) { t4 += Acl[i * NX + a] * sm[L::PBk + i]; t5 += Acl[i * NX + a] * rho[i]; }
        rhon[a] = ((((lx[a] * S(0.5) + t1) + t2) + t3) + t4) + t5;
      }
      }
      __syncwarp();
      cur = 1 - cur;
    }
    // Policy rollout through the nonlinear model, then the clean forward simulation (lane 0).
    if (lane == 0) {
      S dz[NX], z_pert[NX], z_pert_next[NX];
      for (int i = 0; i < NX; ++i) dz[i] = S(0);
      for (int k = 0; k < H; ++k) {
        S du[NU], u_pert[NU];
        mv<NU, NX, S>(sm + L::K + k * NU * NX, dz, du);
        for (int j = 0; j < NU; ++j) u_pert[j] = u[k * NU + j] + (du[j] + sm[L::kappa + k * NU + j]);
        for (int i = 0; i < NX; ++i) {
          z_pert[i] = x[k * NX + i] + dz[i];
          if (Task::is_angle(i)) z_pert[i] = km::wrap_angle(z_pert[i]);
        }
        Task::template step<S>(p, z_pert, u_pert, z_pert_next, u_next + k * NU);
        Task::template state_diff<S>(p, z_pert_next, x + (k + 1) * NX, dz);
      }
      J = rollout<Task, S>(p, x0, ref, u_next, u, x);
    }
    __syncwarp();
    ++done;
    const int stop = __shfl_sync(0xffffffffu, deadline.passed() ? 1 : 0, 0);
    if (stop) break;
  }
  *cost = __shfl_sync(0xffffffffu, J, 0);
  return done;
}

}  // namespace miso::cuda::dev
