// The paper's illustrative 1-D example (spec/reference.md §10): x_{t+1} = x_t + clamp(u_t, -1, 1),
// x_0 = 0, H = 5, cost c(x) = (x^2 + 0.05)(x + 1.5)^2(x - 2)^2 summed over x_0..x_H. Two optima
// (reach -1.5 or 2), which is what makes a single regressor average them.
#pragma once

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"

namespace miso {

struct ToyTask {
  static constexpr int NX = 1, NU = 1, H = 5;
  static constexpr const char* kName = "toy";

  struct Params {
    double u_max = 1.0;
    double well_a = -1.5, well_b = 2.0, floor_eps = 0.05;
  };

  MISO_HD static bool is_angle(int) { return false; }

  template <class S>
  MISO_HD static void control_bounds(const Params& p, S* lb, S* ub) { lb[0] = S(-p.u_max); ub[0] = S(p.u_max); }

  template <class S>
  MISO_HD static void step(const Params& p, const S* x, const S* u, S* x_next, S* u_applied) {
    const S uc = km::clamp(u[0], -p.u_max, p.u_max);
    x_next[0] = x[0] + uc;
    if (u_applied) u_applied[0] = u[0];
  }
  template <class S>
  MISO_HD static void step_jacobians(const Params& p, const S*, const S* u, S* A, S* B) {
    A[0] = S(1);
    B[0] = (km::value(u[0]) < -p.u_max || km::value(u[0]) > p.u_max) ? S(0) : S(1);
  }
  template <class S>
  MISO_HD static void linearize(const Params& p, const S* x, const S* u, S* A, S* B) { step_jacobians(p, x, u, A, B); }

  template <class S>
  MISO_HD static S potential(const Params& p, S x) {
    const S a = x - S(p.well_a), b = x - S(p.well_b);
    return (x * x + S(p.floor_eps)) * a * a * b * b;
  }
  template <class S>
  MISO_HD static S stage_cost(const Params& p, int, const S* x, const S*, const S*) { return potential(p, x[0]); }
  template <class S>
  MISO_HD static S terminal_cost(const Params& p, const S* x, const S*) { return potential(p, x[0]); }

  //! Exact gradient; the Hessian is clipped at 0 (the potential is non-convex between its wells).
  template <class S>
  MISO_HD static void terminal_cost_derivatives(const Params& p, const S* x, const S*, S* lx, S* lxx) {
    const S v = x[0], f = v * v + S(p.floor_eps), a = v - S(p.well_a), b = v - S(p.well_b);
    const S g = a * a * b * b;                                   // (x-a)^2 (x-b)^2
    const S dg = S(2) * a * b * (a + b);                          // d/dx
    const S d2g = S(2) * (b * b + S(4) * a * b + a * a);          // d2/dx2
    lx[0] = S(2) * v * g + f * dg;
    const S h = S(2) * g + S(4) * v * dg + f * d2g;
    lxx[0] = km::value(h) > 0 ? h : S(0);
  }
  template <class S>
  MISO_HD static void stage_cost_derivatives(const Params& p, int, const S* x, const S*, const S* ref,
                                             S* lx, S* lu, S* lxx, S* luu, S* lux) {
    terminal_cost_derivatives(p, x, ref, lx, lxx);
    lu[0] = S(0); luu[0] = S(0); lux[0] = S(0);
  }
  template <class S>
  MISO_HD static void state_diff(const Params&, const S* a, const S* b, S* d) { d[0] = a[0] - b[0]; }
};

}  // namespace miso
