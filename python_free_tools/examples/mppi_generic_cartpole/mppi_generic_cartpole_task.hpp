// MPPI-Generic's cart-pole swing-up as a user task (../shared/spec/mppi_generic_cartpole.md): the
// workload that runs miso's MPPI beside MPPI-Generic (the GPU MPPI library, ACDSLab) on the same card.
// Not a built-in: it reaches miso's solvers only through miso::register_task, like
// python_free_tools/examples/unicycle/ (python_free_tools/examples/WRITING_A_TASK.md).
//
// State (x, xdot, theta, thetadot), theta = 0 hanging down and pi upright, never wrapped (the spec's
// dynamics and cost use theta as it is). One control: the force F, clamped to [-5, 5] N inside the
// dynamics. Explicit Euler at dt = 0.02 s, in the state's own scalar type (float in the closed
// loop, as MPPI-Generic computes). Horizon 100 (MPPI-Generic's example).
#pragma once

#include "kernels/common/dual.hpp"
#include "kernels/common/hd.hpp"
#include "kernels/common/jacobian.hpp"
#include "kernels/common/math.hpp"

namespace mppi_generic {

namespace km = ::miso::km;  // the MISO_HD math (sin, cos, clamp, ...) that also takes dual numbers

struct CartpoleTask {
  static constexpr int NX = 4, NU = 1, H = 100;
  static constexpr const char* kName = "mppi_generic_cartpole";

  struct Params {
    double m_cart = 1.0, m_pole = 1.0, length = 1.0, gravity = 9.81;  // kg, kg, m, m/s^2
    double dt = 0.02;                                                // s per control step
    double f_max = 5.0;                                              // |F| <= f_max N
    double q[NX] = {50.0, 10.0, 200.0, 1.0};  // running cost weights on (x, xdot, theta, thetadot) - goal
    double r = 0.0;                           // control cost weight (MPPI-Generic's example: 0)
    double terminal_weight = 0.0;             // terminal cost = terminal_weight * running state cost (0)
  };

  MISO_HD static bool is_angle(int i) { return i == 2; }

  template <class S>
  MISO_HD static void control_bounds(const Params& p, S* lb, S* ub) { lb[0] = S(-p.f_max); ub[0] = S(p.f_max); }

  //! One Euler step of the spec's dynamics, s = sin(theta), c = cos(theta):
  //!   xddot     = (F + m_p s (l thetadot^2 + g c)) / (m_c + m_p s^2)
  //!   thetaddot = (-F c - m_p l thetadot^2 c s - (m_c + m_p) g s) / (l (m_c + m_p s^2))
  template <class S>
  MISO_HD static void step(const Params& p, const S* x, const S* u, S* xn, S* u_applied) {
    const S F = km::clamp(u[0], -p.f_max, p.f_max);
    const S s = km::sin(x[2]), c = km::cos(x[2]);
    const S om2 = x[3] * x[3];
    const S den = S(p.m_cart) + S(p.m_pole) * s * s;
    const S xacc = (F + S(p.m_pole) * s * (S(p.length) * om2 + S(p.gravity) * c)) / den;
    const S thacc = (-F * c - S(p.m_pole * p.length) * om2 * c * s - S((p.m_cart + p.m_pole) * p.gravity) * s) /
                    (S(p.length) * den);
    const S dt = S(p.dt);
    xn[0] = x[0] + dt * x[1];
    xn[1] = x[1] + dt * xacc;
    xn[2] = x[2] + dt * x[3];
    xn[3] = x[3] + dt * thacc;
    if (u_applied) u_applied[0] = u[0];  // the clamp acts inside the physics, as the built-in cart-pole's
  }
  // Forward-mode dual numbers through step() (kernels/common/jacobian.hpp): exact, and checked
  // against central differences in mppi_generic_cartpole_test.cpp.
  template <class S>
  MISO_HD static void step_jacobians(const Params& p, const S* x, const S* u, S* A, S* B) {
    miso::dual_step_jacobians<CartpoleTask>(p, x, u, A, B);
  }
  template <class S>
  MISO_HD static void linearize(const Params& p, const S* x, const S* u, S* A, S* B) { step_jacobians(p, x, u, A, B); }

  //! Reference rows: the goal (x_goal, 0, pi, 0) broadcast (the spec: x_goal = 20).
  //! l(x, u) = sum_i q_i (x_i - g_i)^2 + r u^2, theta not wrapped (MPPI-Generic's quadratic cost).
  template <class S>
  MISO_HD static S stage_cost(const Params& p, int, const S* x, const S* u, const S* ref) {
    return state_cost(p, x, ref) + S(p.r) * u[0] * u[0];
  }
  template <class S>
  MISO_HD static S terminal_cost(const Params& p, const S* x, const S* ref) {
    return S(p.terminal_weight) * state_cost(p, x, ref);
  }
  // The cost is a convex quadratic: gradients and Hessians exact. With r = 0, luu = 0: MPPI, the
  // task's optimizer, never reads it; box-DDP (1e-11 I) and iLQR (its input trust region) keep their
  // control subproblem positive definite on their own.
  template <class S>
  MISO_HD static void stage_cost_derivatives(const Params& p, int, const S* x, const S* u, const S* ref, S* lx, S* lu,
                                             S* lxx, S* luu, S* lux) {
    state_cost_derivatives(p, 1.0, x, ref, lx, lxx);
    lu[0] = S(2 * p.r) * u[0];
    luu[0] = S(2 * p.r);
    for (int i = 0; i < NU * NX; ++i) lux[i] = S(0);
  }
  template <class S>
  MISO_HD static void terminal_cost_derivatives(const Params& p, const S* x, const S* ref, S* lx, S* lxx) {
    state_cost_derivatives(p, p.terminal_weight, x, ref, lx, lxx);
  }

  template <class S>
  MISO_HD static void state_diff(const Params&, const S* a, const S* b, S* d) {
    for (int i = 0; i < NX; ++i) d[i] = a[i] - b[i];
    d[2] = km::wrap_angle(d[2]);
  }

 private:
  template <class S>
  MISO_HD static S state_cost(const Params& p, const S* x, const S* ref) {
    S c = S(0);
    for (int i = 0; i < NX; ++i) {
      const S e = x[i] - ref[i];
      c = c + S(p.q[i]) * e * e;
    }
    return c;
  }
  template <class S>
  MISO_HD static void state_cost_derivatives(const Params& p, double w, const S* x, const S* ref, S* lx, S* lxx) {
    for (int i = 0; i < NX; ++i) {
      lx[i] = S(2 * w * p.q[i]) * (x[i] - ref[i]);
      for (int j = 0; j < NX; ++j) lxx[i * NX + j] = S(i == j ? 2 * w * p.q[i] : 0.0);
    }
  }
};

}  // namespace mppi_generic
