// First-order box-DDP for one candidate on the device, one thread: a line-for-line port of
// miso/solvers/boxddp.hpp (the reference; tests/cuda/solvers_test.cpp compares the two on sampled
// problems). Plain fixed-size arrays in registers/local memory instead of Eigen. nvcc only.
#pragma once

#include "cuda/solvers/device_common.cuh"
#include "cuda/solvers/device_options.h"
#include "kernels/solvers/boxddp_step.hpp"

namespace miso::cuda::dev {

template <class S, int N>
MISO_DEV void eclamp(S* v, const S* lo, const S* hi) {
#pragma unroll
  for (int i = 0; i < N; ++i) {
    if (v[i] < lo[i]) v[i] = lo[i];
    if (v[i] > hi[i]) v[i] = hi[i];
  }
}

//! Hf^-1 Bm (N,C): reciprocal for N = 1 as the reference, elimination otherwise.
template <int N, int C, class S>
MISO_DEV void qp_solve(const S* Hf, const S* Bm, S* X) {
  if constexpr (N == 1) {
    const S inv = S(1) / Hf[0];
#pragma unroll
    for (int j = 0; j < C; ++j) X[j] = inv * Bm[j];
  } else {
    S M[N * N], R[N * C];
    for (int i = 0; i < N * N; ++i) M[i] = Hf[i];
    for (int i = 0; i < N * C; ++i) R[i] = Bm[i];
    lu_solve<N, C, S>(M, R, X);
  }
}

template <class S, int N>
struct BoxQp {
  S k[N];
  S Hf[N * N];
  bool is_free[N];
};

template <class S, int N>
MISO_DEV S qp_obj(const S* H, const S* q, const S* v) {
  S Hv[N];
  mv<N, N, S>(H, v, Hv);
  S a = S(0), b = S(0);
#pragma unroll
  for (int i = 0; i < N; ++i) a += v[i] * Hv[i];
#pragma unroll
  for (int i = 0; i < N; ++i) b += q[i] * v[i];
  return S(0.5) * a + b;
}

//! Projected Newton box QP (boxddp_detail::pnqp).
template <class S, int N>
MISO_DEV void pnqp(const S* H, const S* q, const S* lo, const S* hi, const S* k_init, int n_iter, BoxQp<S, N>& r) {
  const S kGamma = S(0.1), kDecay = S(0.1), kReg = S(1e-11), kStepTol = S(1e-4);
  constexpr int kArmijoTrials = 10;
#pragma unroll
  for (int i = 0; i < N; ++i) r.k[i] = k_init[i];
  eclamp<S, N>(r.k, lo, hi);
  for (int it = 0; it < n_iter; ++it) {
    S g[N], gf[N];
    mv<N, N, S>(H, r.k, g);
#pragma unroll
    for (int i = 0; i < N; ++i) g[i] += q[i];
#pragma unroll
    for (int i = 0; i < N; ++i) {
      r.is_free[i] = !((r.k[i] == lo[i] && g[i] > 0) || (r.k[i] == hi[i] && g[i] < 0));
      gf[i] = r.is_free[i] ? g[i] : S(0);
    }
#pragma unroll
    for (int i = 0; i < N; ++i)
#pragma unroll
      for (int j = 0; j < N; ++j) r.Hf[i * N + j] = (r.is_free[i] && r.is_free[j]) ? H[i * N + j] : S(0);
#pragma unroll
    for (int i = 0; i < N; ++i) r.Hf[i * N + i] += kReg;
    S dk[N];
    qp_solve<N, 1, S>(r.Hf, gf, dk);
    S n2 = S(0);
#pragma unroll
    for (int i = 0; i < N; ++i) { dk[i] = -dk[i]; n2 += dk[i] * dk[i]; }
    if (!(km::sqrt(n2) >= kStepTol)) return;
    S alpha = S(1), armijo = kGamma;
    S k_trial[N];
#pragma unroll
    for (int i = 0; i < N; ++i) k_trial[i] = r.k[i];
    const S obj_k = qp_obj<S, N>(H, q, r.k);
    for (int count = 0; armijo <= kGamma && count < kArmijoTrials; ++count) {
#pragma unroll
      for (int i = 0; i < N; ++i) k_trial[i] = r.k[i] + alpha * dk[i];
      eclamp<S, N>(k_trial, lo, hi);
      S gd = S(0);
#pragma unroll
      for (int i = 0; i < N; ++i) gd += g[i] * (r.k[i] - k_trial[i]);
      armijo = (obj_k - qp_obj<S, N>(H, q, k_trial)) / gd;
      if (armijo <= kGamma) alpha *= kDecay;
    }
#pragma unroll
    for (int i = 0; i < N; ++i) r.k[i] = k_trial[i];
  }
}

//! boxddp_solve on the device: u (H,NU) initial guess in, best iterate out; x ((H+1),NX) out.
template <class Task, class S>
MISO_DEV int boxddp_solve(const typename Task::Params& p, const BoxDdpOpt& opt, const Deadline& deadline, const S* x0 /*(NX)*/,
                          const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);
  *cost = rollout<Task, S>(p, x0, ref, u, u, x);

  S xs[(H + 1) * NX], us[H * NU], xn[(H + 1) * NX], un[H * NU];
  for (int i = 0; i < (H + 1) * NX; ++i) xs[i] = x[i];
  for (int i = 0; i < H * NU; ++i) us[i] = u[i];
  S J = *cost;
  S A[H * NX * NX], Bm[H * NX * NU], Kg[H * NU * NX], kg[H * NU];

  auto forward = [&](S alpha) {
    for (int i = 0; i < NX; ++i) xn[i] = x0[i];
    S dx[NX];
    for (int i = 0; i < NX; ++i) dx[i] = S(0);
    S Jn = S(0);
    for (int t = 0; t < H; ++t) {
      S ut[NU];
      mv<NU, NX, S>(Kg + t * NU * NX, dx, ut);
      for (int j = 0; j < NU; ++j) ut[j] = (ut[j] + us[t * NU + j]) + alpha * kg[t * NU + j];
      eclamp<S, NU>(ut, lb, ub);
      Task::template step<S>(p, xn + t * NX, ut, xn + (t + 1) * NX, un + t * NU);
      Jn += Task::template stage_cost<S>(p, t, xn + t * NX, un + t * NU, ref + t * NX);
      for (int i = 0; i < NX; ++i) dx[i] = xn[(t + 1) * NX + i] - xs[(t + 1) * NX + i];
    }
    return Jn + Task::template terminal_cost<S>(p, xn + H * NX, ref + H * NX);
  };

  int it = 0, n_not_improved = 0;
  while (it < opt.iterations) {
    ++it;
    for (int t = 0; t < H; ++t)
      Task::template linearize<S>(p, xs + t * NX, us + t * NU, A + t * NX * NX, Bm + t * NX * NU);

    S V[NX * NX], v[NX], k_next[NU];
    Task::template terminal_cost_derivatives<S>(p, xs + H * NX, ref + H * NX, v, V);
    for (int j = 0; j < NU; ++j) k_next[j] = S(0);
    for (int t = H - 1; t >= 0; --t) {
      S lx[NX], lu[NU], lxx[NX * NX], luu[NU * NU], lux[NU * NX];
      Task::template stage_cost_derivatives<S>(p, t, xs + t * NX, us + t * NU, ref + t * NX, lx, lu, lxx, luu, lux);
      const S* At = A + t * NX * NX;
      const S* Bt = Bm + t * NX * NU;
      S AtV[NX * NX], BtV[NU * NX], Qxx[NX * NX], Qux[NU * NX], Quu[NU * NU], qx[NX], qu[NU];
      mtm<NX, NX, NX, S>(At, V, AtV);
      mtm<NU, NX, NX, S>(Bt, V, BtV);
      mm<NX, NX, NX, S>(AtV, At, Qxx);
      mm<NU, NX, NX, S>(BtV, At, Qux);
      mm<NU, NX, NU, S>(BtV, Bt, Quu);
      mtv<NX, NX, S>(At, v, qx);
      mtv<NX, NU, S>(Bt, v, qu);
      for (int i = 0; i < NX * NX; ++i) Qxx[i] = lxx[i] + Qxx[i];
      for (int i = 0; i < NU * NX; ++i) Qux[i] = lux[i] + Qux[i];
      for (int i = 0; i < NU * NU; ++i) Quu[i] = luu[i] + Quu[i];
      for (int i = 0; i < NX; ++i) qx[i] = lx[i] + qx[i];
      for (int j = 0; j < NU; ++j) qu[j] = lu[j] + qu[j];

      S lo[NU], hi[NU];
      for (int j = 0; j < NU; ++j) { lo[j] = lb[j] - us[t * NU + j]; hi[j] = ub[j] - us[t * NU + j]; }
      BoxQp<S, NU> qp;
      pnqp<S, NU>(Quu, qu, lo, hi, k_next, opt.pnqp_iter, qp);
      S Qux_free[NU * NX];
      for (int j = 0; j < NU; ++j)
        for (int i = 0; i < NX; ++i) Qux_free[j * NX + i] = qp.is_free[j] ? Qux[j * NX + i] : S(0);
      S* Kt = Kg + t * NU * NX;
      qp_solve<NU, NX, S>(qp.Hf, Qux_free, Kt);
      for (int i = 0; i < NU * NX; ++i) Kt[i] = -Kt[i];
      for (int j = 0; j < NU; ++j) { kg[t * NU + j] = qp.k[j]; k_next[j] = qp.k[j]; }

      // V = Qxx + Qxu K + K^T Qux + (K^T Quu) K;  v = qx + Qxu k + K^T qu + (K^T Quu) k.
      S QxuK[NX * NX], KtQux[NX * NX], KtQuu[NX * NU], KtQuuK[NX * NX];
      mtm<NX, NU, NX, S>(Qux, Kt, QxuK);
      mtm<NX, NU, NX, S>(Kt, Qux, KtQux);
      mtm<NX, NU, NU, S>(Kt, Quu, KtQuu);
      mm<NX, NU, NX, S>(KtQuu, Kt, KtQuuK);
      for (int i = 0; i < NX * NX; ++i) V[i] = ((Qxx[i] + QxuK[i]) + KtQux[i]) + KtQuuK[i];
      S Qxuk[NX], Ktqu[NX], KtQuuk[NX];
      mtv<NU, NX, S>(Qux, kg + t * NU, Qxuk);
      mtv<NU, NX, S>(Kt, qu, Ktqu);
      mv<NX, NU, S>(KtQuu, kg + t * NU, KtQuuk);
      for (int i = 0; i < NX; ++i) v[i] = ((qx[i] + Qxuk[i]) + Ktqu[i]) + KtQuuk[i];
    }

    if (contract::boxddp_line_search<NX, NU, H>(opt, forward, xs, us, xn, un, J, x, u, *cost, n_not_improved)) break;
    if (deadline.passed()) break;
  }
  return it;
}

}  // namespace miso::cuda::dev

#if defined(__CUDACC__)  // the warp version needs warp intrinsics; the rest also compiles as host code
namespace miso::cuda::dev {

//! Shared-memory layout of one warp's box-DDP (offsets in S).
template <class Task, class S>
struct BoxDdpWarpSmem {
  static constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  static constexpr int kLin = NX * NX + NX * NU;                          // A | B
  static constexpr int kDer = NX + NU + NX * NX + NU * NU + NU * NX;      // lx | lu | lxx | luu | lux
  static constexpr int lin = 0, der = lin + H * kLin, K = der + H * kDer, k = K + H * NU * NX, x = k + H * NU,
                       u = x + (H + 1) * NX, xs = u + H * NU, us = xs + (H + 1) * NX, xn = us + H * NU,
                       un = xn + (H + 1) * NX, V = un + H * NU, v = V + NX * NX, AtV = v + NX, BtV = AtV + NX * NX,
                       Qxx = BtV + NU * NX, Qux = Qxx + NX * NX, Quu = Qux + NU * NX, qx = Quu + NU * NU,
                       qu = qx + NX, KtQuu = qu + NU, total = KtQuu + NX * NU;
  static constexpr size_t bytes = sizeof(S) * total;
};

/*! box-DDP for one candidate by one warp: the same iterates as boxddp_solve, bit for bit (every
 element is computed by one lane in the same order as the thread version, and the units are built
 without contraction). Lane -> data: the linearization and cost derivatives of step t go to lane
 t mod 32; in the backward pass lane l owns elements l, l+32, ... of each small product, with
 __syncwarp between dependent products; the box QP of a stage (NU x NU) runs redundantly on every
 lane (identical inputs, identical result, no broadcast); the forward passes are serial (lane 0).
 Shared memory (per warp): BoxDdpWarpSmem; u holds the initial guess on entry and the best iterate
 on return, x its states; *cost written by every lane. */
template <class Task, class S>
MISO_DEV int boxddp_solve_warp(const typename Task::Params& p, const BoxDdpOpt& opt, const Deadline& deadline,
                               const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* sm, S* cost, int lane) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  using L = BoxDdpWarpSmem<Task, S>;
  S* x = sm + L::x;
  S* u = sm + L::u;
  S* xs = sm + L::xs;
  S* us = sm + L::us;
  S* xn = sm + L::xn;
  S* un = sm + L::un;
  S* Kg = sm + L::K;
  S* kg = sm + L::k;
  S lb[NU], ub[NU];
  Task::template control_bounds<S>(p, lb, ub);
  S best = S(0);
  if (lane == 0) best = rollout<Task, S>(p, x0, ref, u, u, x);
  __syncwarp();
  for (int i = lane; i < (H + 1) * NX; i += 32) xs[i] = x[i];
  for (int i = lane; i < H * NU; i += 32) us[i] = u[i];
  S J = __shfl_sync(0xffffffffu, best, 0);
  best = J;
  __syncwarp();

  int it = 0, n_not_improved = 0;
  while (it < opt.iterations) {
    ++it;
    for (int t = lane; t < H; t += 32) {
      S* lin = sm + L::lin + t * L::kLin;
      S* d = sm + L::der + t * L::kDer;
      Task::template linearize<S>(p, xs + t * NX, us + t * NU, lin, lin + NX * NX);
      Task::template stage_cost_derivatives<S>(p, t, xs + t * NX, us + t * NU, ref + t * NX, d, d + NX, d + NX + NU,
                                               d + NX + NU + NX * NX, d + NX + NU + NX * NX + NU * NU);
    }
    if (lane == 0) Task::template terminal_cost_derivatives<S>(p, xs + H * NX, ref + H * NX, sm + L::v, sm + L::V);
    __syncwarp();
    S k_next[NU];
    for (int j = 0; j < NU; ++j) k_next[j] = S(0);
    for (int t = H - 1; t >= 0; --t) {
      const S* At = sm + L::lin + t * L::kLin;
      const S* Bt = At + NX * NX;
      const S* lx = sm + L::der + t * L::kDer;
      const S* lu = lx + NX;
      const S* lxx = lu + NU;
      const S* luu = lxx + NX * NX;
      const S* lux = luu + NU * NU;
      const S* V = sm + L::V;
      const S* v = sm + L::v;
      // AtV = A^T V | BtV = B^T V (mtm in the thread version).
      for (int e = lane; e < NX * NX + NU * NX; e += 32) {
        if (e < NX * NX) {
          const int r = e / NX, c = e % NX;
          S s = S(0);
          for (int i = 0; i < NX; ++i) s += At[i * NX + r] * V[i * NX + c];
          sm[L::AtV + e] = s;
        } else {
          const int f = e - NX * NX, r = f / NX, c = f % NX;
          S s = S(0);
          for (int i = 0; i < NX; ++i) s += Bt[i * NU + r] * V[i * NX + c];
          sm[L::BtV + f] = s;
        }
      }
      __syncwarp();
      // Qxx = lxx + AtV A | Qux = lux + BtV A | Quu = luu + BtV B | qx = lx + A^T v | qu = lu + B^T v.
      for (int e = lane; e < NX * NX + NU * NX + NU * NU + NX + NU; e += 32) {
        S s = S(0);
        if (e < NX * NX) {
          const int r = e / NX, c = e % NX;
          for (int i = 0; i < NX; ++i) s += sm[L::AtV + r * NX + i] * At[i * NX + c];
          sm[L::Qxx + e] = lxx[e] + s;
        } else if (e < NX * NX + NU * NX) {
          const int f = e - NX * NX, r = f / NX, c = f % NX;
          for (int i = 0; i < NX; ++i) s += sm[L::BtV + r * NX + i] * At[i * NX + c];
          sm[L::Qux + f] = lux[f] + s;
        } else if (e < NX * NX + NU * NX + NU * NU) {
          const int f = e - NX * NX - NU * NX, r = f / NU, c = f % NU;
          for (int i = 0; i < NX; ++i) s += sm[L::BtV + r * NX + i] * Bt[i * NU + c];
          sm[L::Quu + f] = luu[f] + s;
        } else if (e < NX * NX + NU * NX + NU * NU + NX) {
          const int c = e - NX * NX - NU * NX - NU * NU;
          for (int r = 0; r < NX; ++r) s += At[r * NX + c] * v[r];
          sm[L::qx + c] = lx[c] + s;
        } else {
          const int c = e - NX * NX - NU * NX - NU * NU - NX;
          for (int r = 0; r < NX; ++r) s += Bt[r * NU + c] * v[r];
          sm[L::qu + c] = lu[c] + s;
        }
      }
      __syncwarp();
      // The stage's box QP and gain, on every lane (NU is 1 or 2): same inputs, same result.
      S Quu[NU * NU], qu[NU], lo[NU], hi[NU];
      for (int i = 0; i < NU * NU; ++i) Quu[i] = sm[L::Quu + i];
      for (int j = 0; j < NU; ++j) {
        qu[j] = sm[L::qu + j];
        lo[j] = lb[j] - us[t * NU + j];
        hi[j] = ub[j] - us[t * NU + j];
      }
      BoxQp<S, NU> qp;
      pnqp<S, NU>(Quu, qu, lo, hi, k_next, opt.pnqp_iter, qp);
      S Qux_free[NU * NX], Kt[NU * NX];
      for (int j = 0; j < NU; ++j)
        for (int i = 0; i < NX; ++i) Qux_free[j * NX + i] = qp.is_free[j] ? sm[L::Qux + j * NX + i] : S(0);
      qp_solve<NU, NX, S>(qp.Hf, Qux_free, Kt);
      for (int j = 0; j < NU; ++j) k_next[j] = qp.k[j];
      S* Kk = Kg + t * NU * NX;
      for (int e = lane; e < NU * NX + NU; e += 32) {
        if (e < NU * NX) Kk[e] = -Kt[e];
        else kg[t * NU + (e - NU * NX)] = qp.k[e - NU * NX];
      }
      __syncwarp();
      // KtQuu = K^T Quu (mtm<NX,NU,NU>).
      for (int e = lane; e < NX * NU; e += 32) {
        const int r = e / NU, c = e % NU;
        S s = S(0);
        for (int i = 0; i < NU; ++i) s += Kk[i * NX + r] * Quu[i * NU + c];
        sm[L::KtQuu + e] = s;
      }
      __syncwarp();
      // V = Qxx + Qxu K + K^T Qux + (K^T Quu) K;  v = qx + Qxu k + K^T qu + (K^T Quu) k.
      const S* Qux = sm + L::Qux;
      const S* KtQuu = sm + L::KtQuu;
      const S* kt = kg + t * NU;
      for (int e = lane; e < NX * NX + NX; e += 32) {
        if (e < NX * NX) {
          const int r = e / NX, c = e % NX;
          S a = S(0), b = S(0), d = S(0);
          for (int i = 0; i < NU; ++i) a += Qux[i * NX + r] * Kk[i * NX + c];
          for (int i = 0; i < NU; ++i) b += Kk[i * NX + r] * Qux[i * NX + c];
          for (int i = 0; i < NU; ++i) d += KtQuu[r * NU + i] * Kk[i * NX + c];
          sm[L::V + e] = ((sm[L::Qxx + e] + a) + b) + d;
        } else {
          const int c = e - NX * NX;
          S a = S(0), b = S(0), d = S(0);
          for (int r = 0; r < NU; ++r) a += Qux[r * NX + c] * kt[r];
          for (int r = 0; r < NU; ++r) b += Kk[r * NX + c] * qu[r];
          for (int i = 0; i < NU; ++i) d += KtQuu[c * NU + i] * kt[i];
          sm[L::v + c] = ((sm[L::qx + c] + a) + b) + d;
        }
      }
      __syncwarp();
    }

    // Line search and the best-so-far bookkeeping on lane 0 (serial in t); the decision is broadcast.
    int stop = 0;
    if (lane == 0) {
      auto forward = [&](S alpha) {
        for (int i = 0; i < NX; ++i) xn[i] = x0[i];
        S dx[NX];
        for (int i = 0; i < NX; ++i) dx[i] = S(0);
        S Jn = S(0);
        for (int t = 0; t < H; ++t) {
          S ut[NU];
          mv<NU, NX, S>(Kg + t * NU * NX, dx, ut);
          for (int j = 0; j < NU; ++j) ut[j] = (ut[j] + us[t * NU + j]) + alpha * kg[t * NU + j];
          eclamp<S, NU>(ut, lb, ub);
          Task::template step<S>(p, xn + t * NX, ut, xn + (t + 1) * NX, un + t * NU);
          Jn += Task::template stage_cost<S>(p, t, xn + t * NX, un + t * NU, ref + t * NX);
          for (int i = 0; i < NX; ++i) dx[i] = xn[(t + 1) * NX + i] - xs[(t + 1) * NX + i];
        }
        return Jn + Task::template terminal_cost<S>(p, xn + H * NX, ref + H * NX);
      };
      const bool converged = contract::boxddp_line_search<NX, NU, H>(opt, forward, xs, us, xn, un, J, x, u, best, n_not_improved);
      stop = (converged || deadline.passed()) ? 1 : 0;
    }
    __syncwarp();
    if (__shfl_sync(0xffffffffu, stop, 0)) break;
  }
  *cost = __shfl_sync(0xffffffffu, best, 0);
  return it;
}

}  // namespace miso::cuda::dev
#endif  // __CUDACC__
