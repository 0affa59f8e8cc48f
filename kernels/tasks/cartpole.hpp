// Cart-pole swing-up/balance as the paper's box-DDP task uses it (spec/reference.md §6.1):
// state (x, xdot, theta, thetadot), theta = 0 upright; one control step = two explicit-Euler
// sub-steps of dt each (0.2 s per control), computed in double and rounded to the state type.
// host/ solvers, cuda/ kernels and the Transformer's state loss all call this one definition.
#pragma once

#include "kernels/common/dual.hpp"
#include "kernels/common/hd.hpp"
#include "kernels/common/jacobian.hpp"
#include "kernels/common/math.hpp"

namespace miso {

struct CartpoleTask {
  static constexpr int NX = 4, NU = 1, H = 9;  // 10 states x_0..x_9, 9 controls (u_9 = 0 dropped)
  static constexpr const char* kName = "cartpole";

  struct Params {
    double m_cart = 1.0, m_pole = 0.3, half_length = 0.5, gravity = -9.81;  // gravity enters as -g
    double dt = 0.1;
    int n_substeps = 2;
    double u_max = 5.5;                                 // |u| <= u_max, clamped inside the dynamics
    double q[NX] = {0.1, 0.01, 1.0, 0.01};              // goal weights, code order (x, xdot, th, thdot)
    double r = 1e-4;                                    // control weight
  };

  MISO_HD static bool is_angle(int i) { return i == 2; }

  template <class S>
  MISO_HD static void control_bounds(const Params& p, S* lb, S* ub) { lb[0] = S(-p.u_max); ub[0] = S(p.u_max); }

  template <class S>
  MISO_HD static void step(const Params& p, const S* x, const S* u, S* x_next, S* u_applied) {
    using W = Wide<S>;
    const W uc = km::clamp(W(u[0]), -p.u_max, p.u_max);
    W px = W(x[0]), v = W(x[1]), th = W(x[2]), om = W(x[3]);
    const double mt = p.m_cart + p.m_pole;
    for (int s = 0; s < p.n_substeps; ++s) {
      const W st = km::sin(th), ct = km::cos(th);
      const W tmp = (uc + p.half_length * p.m_pole * om * om * st) / mt;
      const W thacc = (-p.gravity * st - ct * tmp) / (p.half_length * (4.0 / 3.0 - p.m_pole * ct * ct / mt));
      const W xacc = tmp - p.half_length * p.m_pole * thacc * ct / mt;
      const W px1 = px + p.dt * v, v1 = v + p.dt * xacc, th1 = km::wrap_angle(th + p.dt * om), om1 = om + p.dt * thacc;
      px = px1; v = v1; th = th1; om = om1;
    }
    x_next[0] = S(px); x_next[1] = S(v); x_next[2] = S(th); x_next[3] = S(om);
    if (u_applied) u_applied[0] = u[0];  // the clamp acts inside the physics; the reference keeps u
  }

  template <class S>
  MISO_HD static void step_jacobians(const Params& p, const S* x, const S* u, S* A, S* B) {
    dual_step_jacobians<CartpoleTask>(p, x, u, A, B);
  }
  template <class S>
  MISO_HD static void linearize(const Params& p, const S* x, const S* u, S* A, S* B) {
    step_jacobians(p, x, u, A, B);
  }

  //! l(x, u) = 1/2 (x - g)^T Q (x - g) + 1/2 r u^2, no angle wrapping (the reference's quadratic form).
  template <class S>
  MISO_HD static S stage_cost(const Params& p, int, const S* x, const S* u, const S* ref) {
    return terminal_cost(p, x, ref) + S(0.5 * p.r) * u[0] * u[0];
  }
  template <class S>
  MISO_HD static S terminal_cost(const Params& p, const S* x, const S* ref) {
    S c = S(0);
    for (int i = 0; i < NX; ++i) { const S e = x[i] - ref[i]; c = c + S(0.5 * p.q[i]) * e * e; }
    return c;
  }
  template <class S>
  MISO_HD static void stage_cost_derivatives(const Params& p, int, const S* x, const S* u, const S* ref,
                                             S* lx, S* lu, S* lxx, S* luu, S* lux) {
    terminal_cost_derivatives(p, x, ref, lx, lxx);
    lu[0] = S(p.r) * u[0];
    luu[0] = S(p.r);
    for (int i = 0; i < NX; ++i) lux[i] = S(0);
  }
  template <class S>
  MISO_HD static void terminal_cost_derivatives(const Params& p, const S* x, const S* ref, S* lx, S* lxx) {
    for (int i = 0; i < NX; ++i) {
      lx[i] = S(p.q[i]) * (x[i] - ref[i]);
      for (int j = 0; j < NX; ++j) lxx[i * NX + j] = i == j ? S(p.q[i]) : S(0);
    }
  }

  template <class S>
  MISO_HD static void state_diff(const Params&, const S* a, const S* b, S* d) {
    for (int i = 0; i < NX; ++i) d[i] = a[i] - b[i];
    d[2] = km::wrap_angle(d[2]);
  }
};

}  // namespace miso
