// iLQR with trust region for one candidate on the device. One thread: the CPU's own iterations
// (kernels/solvers/ilqr.hpp, which miso/solvers/ilqr.hpp calls too) over per-thread arrays. One warp:
// ilqr_solve_warp below, the same iterates up to the summation order. tests/cuda/solvers_test.cpp
// compares both with the CPU. nvcc only.
#pragma once

#include "cuda/solvers/device_common.cuh"
#include "cuda/solvers/device_options.h"
#include "kernels/solvers/ilqr.hpp"

namespace miso::cuda::dev {

template <class Task, class S>
MISO_DEV int ilqr_solve(const typename Task::Params& p, const IlqrOpt& opt, const Deadline& deadline, const S* x0 /*(NX)*/,
                        const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  S q_tr[NX], r_tr[NU];
  for (int i = 0; i < NX; ++i) q_tr[i] = S(opt.q_tr[i]);
  for (int j = 0; j < NU; ++j) r_tr[j] = S(opt.r_tr[j]);
  S K_all[H * NU * NX], kappa_all[H * NU], u_next[H * NU];
  return ::miso::contract::ilqr_iterations<Task, S>(p, q_tr, r_tr, opt.iterations, deadline, x0, ref, u, x, cost, K_all,
                                                    kappa_all, u_next);
}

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
