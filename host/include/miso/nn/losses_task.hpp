// The MISO losses for one task type (declared in miso/nn/losses.hpp); a header so that
// miso::register_task<Task>() (miso/register_task.hpp) instantiates it for any task. Per problem b
// (in parallel, miso::parallel_for): per-candidate control and state losses with their gradients, the K x K pairwise
// distances, the selection, then the weighted gradient.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "miso/nn/losses.hpp"
#include "miso/parallel.hpp"

namespace miso::nn {

template <class Task, class S>
LossTerms miso_loss_task(const typename Task::Params& params, LossKind kind, const LossWeights& w, const S* u, const S* u_star,
                         const S* x_star, int B, int K, S* du) {
  constexpr int NX = Task::NX, NU = Task::NU, T = Task::H;
  const bool use_state = w.state != 0;
  const bool use_pd = (kind == LossKind::Pd || kind == LossKind::Mix) && w.pd != 0 && K > 1;
  const bool select = kind == LossKind::Wta || kind == LossKind::Mix;
  // per-(b, k) values; summed into the result in a fixed order after the parallel loop
  std::vector<double> Lc(static_cast<size_t>(B) * K), Ls(Lc.size(), 0.0), Lp(Lc.size(), 0.0), coef(Lc.size(), 0.0);
  if (du) std::fill(du, du + static_cast<size_t>(B) * T * K * NU, S(0));
  auto U = [&](int b, int t, int k, int d) -> const S& { return u[((static_cast<size_t>(b) * T + t) * K + k) * NU + d]; };

  auto per_problem = [&](int b) {
    std::vector<S> gc(static_cast<size_t>(K) * T * NU), gs(gc.size(), S(0));  // dL_ctrl/du, dL_state/du per k
    std::vector<S> dist(static_cast<size_t>(K) * K, S(0));
    const S* us = u_star + static_cast<size_t>(b) * T * NU;
    const S* xs = x_star + static_cast<size_t>(b) * (T + 1) * NX;
    for (int k = 0; k < K; ++k) {
      // control loss: mean over t and d
      S lc = S(0);
      for (int t = 0; t < T; ++t)
        for (int d = 0; d < NU; ++d) {
          const S e = U(b, t, k, d) - us[t * NU + d];
          lc += e * e;
          gc[(static_cast<size_t>(k) * T + t) * NU + d] = S(2) * e / S(T * NU);
        }
      Lc[static_cast<size_t>(b) * K + k] = static_cast<double>(lc / S(T * NU));
      if (!use_state) continue;
      // state loss: roll out from x*_0, mean over t = 1..T and the features of state_diff^2
      S x[(T + 1) * NX], uk[T * NU], lam[NX], A[NX * NX], Bm[NX * NU], dd[NX];
      for (int t = 0; t < T; ++t)
        for (int d = 0; d < NU; ++d) uk[t * NU + d] = U(b, t, k, d);
      for (int i = 0; i < NX; ++i) x[i] = xs[i];
      for (int t = 0; t < T; ++t) Task::template step<S>(params, x + t * NX, uk + t * NU, x + (t + 1) * NX, nullptr);
      S ls = S(0);
      std::vector<S> direct((T + 1) * NX, S(0));  // dL_state/dx_t through state_diff (slope 1, wraps included)
      for (int t = 1; t <= T; ++t) {
        Task::template state_diff<S>(params, x + t * NX, xs + t * NX, dd);
        for (int i = 0; i < NX; ++i) {
          ls += dd[i] * dd[i];
          direct[t * NX + i] = S(2) * dd[i] / S(T * NX);
        }
      }
      Ls[static_cast<size_t>(b) * K + k] = static_cast<double>(ls / S(T * NX));
      // adjoint: lam_T = direct_T; du_t = B_t^T lam_{t+1}; lam_t = direct_t + A_t^T lam_{t+1}
      for (int i = 0; i < NX; ++i) lam[i] = direct[T * NX + i];
      for (int t = T - 1; t >= 0; --t) {
        Task::template step_jacobians<S>(params, x + t * NX, uk + t * NU, A, Bm);
        for (int d = 0; d < NU; ++d) {
          S g = S(0);
          for (int i = 0; i < NX; ++i) g += Bm[i * NU + d] * lam[i];
          gs[(static_cast<size_t>(k) * T + t) * NU + d] = g;
        }
        S nl[NX];
        for (int j = 0; j < NX; ++j) {
          S g = direct[t * NX + j];
          for (int i = 0; i < NX; ++i) g += A[i * NX + j] * lam[i];
          nl[j] = g;
        }
        for (int j = 0; j < NX; ++j) lam[j] = nl[j];
      }
    }
    // pairwise term: d[k][j] = mean_t ||u_tk - u_tj||, L_pd[k] = mean_j tanh(-scale d[k][j]) (self pair included)
    if (use_pd) {
      for (int k = 0; k < K; ++k)
        for (int j = k + 1; j < K; ++j) {
          S s = S(0);
          for (int t = 0; t < T; ++t) {
            S n2 = S(0);
            for (int d = 0; d < NU; ++d) { const S e = U(b, t, k, d) - U(b, t, j, d); n2 += e * e; }
            s += std::sqrt(n2);
          }
          dist[static_cast<size_t>(k) * K + j] = dist[static_cast<size_t>(j) * K + k] = s / S(T);
        }
      for (int k = 0; k < K; ++k) {
        S s = S(0);
        for (int j = 0; j < K; ++j) s += std::tanh(-S(w.pd_scale) * dist[static_cast<size_t>(k) * K + j]);
        Lp[static_cast<size_t>(b) * K + k] = static_cast<double>(s / S(K));
      }
    }
    // reduction: coefficient of each L_w[b, k] in the total
    const size_t o = static_cast<size_t>(b) * K;
    if (!select) {
      for (int k = 0; k < K; ++k) coef[o + k] = 1.0 / (static_cast<double>(B) * K);
    } else {
      int best = 0;
      double best_v = 0;
      for (int k = 0; k < K; ++k) {
        double v = w.ctrl * Lc[o + k] + w.state * Ls[o + k];
        if (kind == LossKind::Mix) v += w.pd * Lp[o + k];
        if (k == 0 || v < best_v) { best = k; best_v = v; }
      }
      coef[o + best] = 1.0 / B;
    }
    if (!du) return;
    S* g = du + static_cast<size_t>(b) * T * K * NU;
    for (int k = 0; k < K; ++k) {
      const S c = S(coef[o + k]);
      if (c == S(0)) continue;
      for (int t = 0; t < T; ++t)
        for (int d = 0; d < NU; ++d) {
          const size_t gi = (static_cast<size_t>(k) * T + t) * NU + d;
          g[(static_cast<size_t>(t) * K + k) * NU + d] += c * (S(w.ctrl) * gc[gi] + S(w.state) * gs[gi]);
        }
      if (!use_pd) continue;
      // d L_pd[k] / d u: each pair (k, j) moves u_k along +n and u_j along -n, n = (u_tk - u_tj)/||.||
      for (int j = 0; j < K; ++j) {
        if (j == k) continue;
        const S th = std::tanh(-S(w.pd_scale) * dist[static_cast<size_t>(k) * K + j]);
        const S gpair = c * S(w.pd) / S(K) * (-S(w.pd_scale)) * (S(1) - th * th) / S(T);
        for (int t = 0; t < T; ++t) {
          S n2 = S(0);
          for (int d = 0; d < NU; ++d) { const S e = U(b, t, k, d) - U(b, t, j, d); n2 += e * e; }
          const S nrm = std::sqrt(n2);
          if (nrm == S(0)) continue;  // subgradient 0 where two candidates coincide
          for (int d = 0; d < NU; ++d) {
            const S n = (U(b, t, k, d) - U(b, t, j, d)) / nrm;
            g[(static_cast<size_t>(t) * K + k) * NU + d] += gpair * n;
            g[(static_cast<size_t>(t) * K + j) * NU + d] -= gpair * n;
          }
        }
      }
    }
  };
  miso::parallel_for(B, [&](int64_t b) { per_problem(static_cast<int>(b)); });
  LossTerms r;
  for (size_t i = 0; i < Lc.size(); ++i) {
    r.total += coef[i] * (w.ctrl * Lc[i] + w.state * Ls[i] + (use_pd ? w.pd * Lp[i] : 0.0));
    r.ctrl += coef[i] * Lc[i];
    r.state += coef[i] * Ls[i];
    r.pd += coef[i] * Lp[i];
  }
  return r;
}

}  // namespace miso::nn
