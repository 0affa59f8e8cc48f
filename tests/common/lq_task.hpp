// A linear-quadratic task satisfying kernels/tasks/task_concept.hpp, for solver-vs-KKT tests:
// x' = A x + B u, l = 1/2 (x-r)^T Q (x-r) + 1/2 u^T R u, terminal 1/2 (x-r)^T Qf (x-r).
// Bounds are configurable so the same task serves unconstrained LQR and box-QP checks.
#pragma once

#include "kernels/common/hd.hpp"

namespace miso::test {

template <int NX_, int NU_, int H_>
struct LqTask {
  static constexpr int NX = NX_, NU = NU_, H = H_;
  static constexpr const char* kName = "lq";
  struct Params {
    double A[NX * NX] = {}, B[NX * NU] = {};
    double Q[NX * NX] = {}, R[NU * NU] = {}, Qf[NX * NX] = {};
    double lb[NU] = {}, ub[NU] = {};
  };
  MISO_HD static bool is_angle(int) { return false; }
  template <class S> static void control_bounds(const Params& p, S* lb, S* ub) {
    for (int j = 0; j < NU; ++j) { lb[j] = S(p.lb[j]); ub[j] = S(p.ub[j]); }
  }
  template <class S> static void step(const Params& p, const S* x, const S* u, S* xn, S* ua) {
    for (int i = 0; i < NX; ++i) {
      S v = S(0);
      for (int j = 0; j < NX; ++j) v = v + S(p.A[i * NX + j]) * x[j];
      for (int j = 0; j < NU; ++j) v = v + S(p.B[i * NU + j]) * u[j];
      xn[i] = v;
    }
    if (ua) for (int j = 0; j < NU; ++j) ua[j] = u[j];
  }
  template <class S> static void step_jacobians(const Params& p, const S*, const S*, S* A, S* B) {
    for (int i = 0; i < NX * NX; ++i) A[i] = S(p.A[i]);
    for (int i = 0; i < NX * NU; ++i) B[i] = S(p.B[i]);
  }
  template <class S> static void linearize(const Params& p, const S* x, const S* u, S* A, S* B) { step_jacobians(p, x, u, A, B); }
  template <class S> static S quad(const double* M, const S* v, int n) {
    S c = S(0);
    for (int i = 0; i < n; ++i) for (int j = 0; j < n; ++j) c = c + S(0.5 * M[i * n + j]) * v[i] * v[j];
    return c;
  }
  template <class S> static S stage_cost(const Params& p, int, const S* x, const S* u, const S* r) {
    S e[NX]; for (int i = 0; i < NX; ++i) e[i] = x[i] - r[i];
    return quad(p.Q, e, NX) + quad(p.R, u, NU);
  }
  template <class S> static S terminal_cost(const Params& p, const S* x, const S* r) {
    S e[NX]; for (int i = 0; i < NX; ++i) e[i] = x[i] - r[i];
    return quad(p.Qf, e, NX);
  }
  template <class S> static void stage_cost_derivatives(const Params& p, int, const S* x, const S* u, const S* r,
                                                        S* lx, S* lu, S* lxx, S* luu, S* lux) {
    for (int i = 0; i < NX; ++i) {
      lx[i] = S(0);
      for (int j = 0; j < NX; ++j) { lx[i] = lx[i] + S(p.Q[i * NX + j]) * (x[j] - r[j]); lxx[i * NX + j] = S(p.Q[i * NX + j]); }
    }
    for (int i = 0; i < NU; ++i) {
      lu[i] = S(0);
      for (int j = 0; j < NU; ++j) { lu[i] = lu[i] + S(p.R[i * NU + j]) * u[j]; luu[i * NU + j] = S(p.R[i * NU + j]); }
      for (int j = 0; j < NX; ++j) lux[i * NX + j] = S(0);
    }
  }
  template <class S> static void terminal_cost_derivatives(const Params& p, const S* x, const S* r, S* lx, S* lxx) {
    for (int i = 0; i < NX; ++i) {
      lx[i] = S(0);
      for (int j = 0; j < NX; ++j) { lx[i] = lx[i] + S(p.Qf[i * NX + j]) * (x[j] - r[j]); lxx[i * NX + j] = S(p.Qf[i * NX + j]); }
    }
  }
  template <class S> static void state_diff(const Params&, const S* a, const S* b, S* d) {
    for (int i = 0; i < NX; ++i) d[i] = a[i] - b[i];
  }
};

}  // namespace miso::test
