// First-order box-DDP on the host, one candidate per call: mpc.pytorch's box-constrained iLQR as the
// paper vendors it (spec/reference.md §7.1), with MISO's "best so far starts from the initial guess".
// Generic over any Task (kernels/tasks/task_concept.hpp); the box QP uses Eigen fixed-size matrices.
// The CPU reference for a CUDA box-DDP; itself checked against shared/fixtures/cartpole_boxddp.json
// (tests/host/solvers/boxddp_test.cpp).
#pragma once

#include <Eigen/Dense>

#include "miso/solvers/common.hpp"
#include "kernels/common/math.hpp"
#include "kernels/solvers/boxddp_step.hpp"
#include "miso/options.hpp"

namespace miso::host {
namespace boxddp_detail {

//! Row-major like the task arrays (a column vector keeps Eigen's default, which is the same layout).
template <class S, int R, int C>
using Mat = Eigen::Matrix<S, R, C, (C == 1 && R != 1) ? Eigen::ColMajor : Eigen::RowMajor>;
template <class S, int N>
using Vec = Mat<S, N, 1>;

//! Elementwise clamp with the reference's eclamp semantics (a NaN stays NaN).
template <class S, int N>
Vec<S, N> eclamp(Vec<S, N> v, const Vec<S, N>& lo, const Vec<S, N>& hi) {
  for (int i = 0; i < N; ++i) {
    if (v[i] < lo[i]) v[i] = lo[i];
    if (v[i] > hi[i]) v[i] = hi[i];
  }
  return v;
}

//! Hf^-1 B. For one control the reference multiplies by the reciprocal; otherwise it LU-solves.
template <class S, int N, int C>
Mat<S, N, C> solve(const Mat<S, N, N>& Hf, const Mat<S, N, C>& B) {
  if constexpr (N == 1) {
    return (S(1) / Hf(0, 0)) * B;
  } else {
    return Hf.partialPivLu().solve(B);
  }
}

//! The box QP of one stage and what the gain needs from it.
template <class S, int N>
struct BoxQp {
  Vec<S, N> k;          //!< the minimizer found (the control step)
  Mat<S, N, N> Hf;      //!< Quu with clamped rows/cols zeroed, + 1e-11 I (of the last Newton iteration)
  bool is_free[N];      //!< free set of the last Newton iteration (computed before its step)
};

//! Projected Newton (mpc.pytorch pnqp): min 1/2 k^T H k + q^T k, lo <= k <= hi, from k_init.
template <class S, int N>
BoxQp<S, N> pnqp(const Mat<S, N, N>& H, const Vec<S, N>& q, const Vec<S, N>& lo, const Vec<S, N>& hi,
                 const Vec<S, N>& k_init, int n_iter) {
  const S kGamma = S(0.1), kDecay = S(0.1), kReg = S(1e-11), kStepTol = S(1e-4);
  constexpr int kArmijoTrials = 10;
  auto obj = [&](const Vec<S, N>& v) { return S(0.5) * v.dot(H * v) + q.dot(v); };
  BoxQp<S, N> r;
  r.k = eclamp(k_init, lo, hi);
  for (int it = 0; it < n_iter; ++it) {
    const Vec<S, N> g = H * r.k + q;
    Vec<S, N> gf = g;
    for (int i = 0; i < N; ++i) {
      // Exact equality on purpose: eclamp puts a clamped entry exactly on its bound.
      r.is_free[i] = !((r.k[i] == lo[i] && g[i] > 0) || (r.k[i] == hi[i] && g[i] < 0));
      if (!r.is_free[i]) gf[i] = S(0);
    }
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) r.Hf(i, j) = (r.is_free[i] && r.is_free[j]) ? H(i, j) : S(0);
    r.Hf += kReg * Mat<S, N, N>::Identity();
    const Vec<S, N> dk = -solve<S, N, 1>(r.Hf, gf);
    if (!(dk.norm() >= kStepTol)) return r;  // converged (a NaN step also stops, as in the reference)
    // Projected Armijo search; the last trial is kept even if it never passed.
    S alpha = S(1), armijo = kGamma;
    Vec<S, N> k_trial = r.k;
    for (int count = 0; armijo <= kGamma && count < kArmijoTrials; ++count) {
      k_trial = eclamp<S, N>(r.k + alpha * dk, lo, hi);
      armijo = (obj(r.k) - obj(k_trial)) / g.dot(r.k - k_trial);
      if (armijo <= kGamma) alpha *= kDecay;
    }
    r.k = k_trial;
  }
  return r;
}

}  // namespace boxddp_detail

//! Solves one candidate. u: (H,NU) initial guess in, solution out; x: ((H+1),NX) out; *cost: J of the
//! returned (x,u). Returns the number of iterations run. Never returns NaN/Inf values unless the
//! initial guess itself is non-finite (the caller detects that): "best" starts at the initial guess
//! and only a finite J' can replace it. Controls are stored as Task::step applies them (u_applied),
//! the initial guess included; for cart-pole, reacher and toy that is the input itself.
template <class Task, class S>
int boxddp_solve(const typename Task::Params& p, const miso::BoxDdpOptions& opt, const CandidateContext& ctx,
                 const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/, S* u /*(H,NU)*/, S* x /*((H+1),NX)*/, S* cost /*(1)*/) {
  using namespace boxddp_detail;
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  using VecX = Vec<S, NX>;
  using VecU = Vec<S, NU>;
  using MatXX = Mat<S, NX, NX>;
  using MatUX = Mat<S, NU, NX>;
  using MatUU = Mat<S, NU, NU>;
  using MapX = Eigen::Map<const VecX>;
  using MapU = Eigen::Map<const VecU>;

  VecU lb, ub;
  Task::template control_bounds<S>(p, lb.data(), ub.data());

  // The best iterate lives in the outputs (u, x, *cost); it starts as the initial guess.
  *cost = rollout<Task, S>(p, x0, ref, u, u, x);

  S xs[(H + 1) * NX], us[H * NU];       // current iterate (the last line-search trial, not the best)
  S xn[(H + 1) * NX], un[H * NU];       // forward-pass trial
  for (int i = 0; i < (H + 1) * NX; ++i) xs[i] = x[i];
  for (int i = 0; i < H * NU; ++i) us[i] = u[i];
  S J = *cost;

  MatXX A[H];                           // linearization at the current iterate
  Mat<S, NX, NU> B[H];
  MatUX K[H];                           // feedback gains and steps of the backward pass
  VecU k[H];

  // One forward pass at step size alpha (u' = clamp(u + K dx + alpha k)); writes xn, un, returns J'.
  auto forward = [&](S alpha) {
    for (int i = 0; i < NX; ++i) xn[i] = x0[i];
    VecX dx = VecX::Zero();
    S Jn = S(0);
    for (int t = 0; t < H; ++t) {
      const VecU ut = eclamp<S, NU>((K[t] * dx + MapU(us + t * NU)) + alpha * k[t], lb, ub);
      Task::template step<S>(p, xn + t * NX, ut.data(), xn + (t + 1) * NX, un + t * NU);
      Jn += Task::template stage_cost<S>(p, t, xn + t * NX, un + t * NU, ref + t * NX);
      // Plain difference, as the reference (no angle wrapping of dx).
      dx = MapX(xn + (t + 1) * NX) - MapX(xs + (t + 1) * NX);
    }
    return Jn + Task::template terminal_cost<S>(p, xn + H * NX, ref + H * NX);
  };

  int it = 0, n_not_improved = 0;
  while (it < opt.iterations) {
    ++it;
    for (int t = 0; t < H; ++t) Task::template linearize<S>(p, xs + t * NX, us + t * NU, A[t].data(), B[t].data());

    // Backward pass in delta space. V_H, v_H: the terminal cost's quadratic model. The reference's
    // phantom last control u_H = 0 has no cost gradient, so its step k_H (the warm start of stage
    // H-1) is 0.
    MatXX V;
    VecX v;
    Task::template terminal_cost_derivatives<S>(p, xs + H * NX, ref + H * NX, v.data(), V.data());
    VecU k_next = VecU::Zero();
    for (int t = H - 1; t >= 0; --t) {
      VecX lx;
      VecU lu;
      MatXX lxx;
      MatUU luu;
      MatUX lux;
      Task::template stage_cost_derivatives<S>(p, t, xs + t * NX, us + t * NU, ref + t * NX, lx.data(), lu.data(),
                                                lxx.data(), luu.data(), lux.data());
      const Mat<S, NX, NX> AtV = A[t].transpose() * V;
      const Mat<S, NU, NX> BtV = B[t].transpose() * V;
      const MatXX Qxx = lxx + AtV * A[t];
      const MatUX Qux = lux + BtV * A[t];
      const Mat<S, NX, NU> Qxu = Qux.transpose();
      const MatUU Quu = luu + BtV * B[t];
      const VecX qx = lx + A[t].transpose() * v;
      const VecU qu = lu + B[t].transpose() * v;

      const VecU ut = MapU(us + t * NU);
      const BoxQp<S, NU> qp = pnqp<S, NU>(Quu, qu, lb - ut, ub - ut, k_next, opt.pnqp_iter);
      MatUX Qux_free = Qux;
      for (int j = 0; j < NU; ++j)
        if (!qp.is_free[j]) Qux_free.row(j).setZero();  // clamped controls get no feedback
      K[t] = -solve<S, NU, NX>(qp.Hf, Qux_free);
      k[t] = qp.k;
      k_next = qp.k;

      const Mat<S, NX, NU> Kt = K[t].transpose();
      V = Qxx + Qxu * K[t] + Kt * Qux + (Kt * Quu) * K[t];
      v = qx + Qxu * k[t] + Kt * qu + (Kt * Quu) * k[t];
    }

    // Line search: halve alpha while the cost went up; the last trial is the new iterate.
    if (::miso::contract::boxddp_line_search<NX, NU, H>(opt, forward, xs, us, xn, un, J, x, u, *cost, n_not_improved)) break;
    if (ctx.deadline.passed()) break;
  }
  return it;
}

}  // namespace miso::host
