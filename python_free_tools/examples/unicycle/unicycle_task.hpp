// Example task (the "write your own task" guide, python_free_tools/examples/WRITING_A_TASK.md, walks through
// this file): a unicycle drives to a goal past a round obstacle. Not a built-in: it reaches every
// solver, the Transformer, datagen, training and evaluation only through miso::register_task.
//
// State (px, py, theta, ox, oy): the obstacle centre (ox, oy) rides along as two constant states, so
// it is part of the problem psi = (x0, reference) the network reads, and every problem can put it
// elsewhere. Controls (v, omega), clamped to the box inside the dynamics. Two ways around the
// obstacle (left, right) make the problem multimodal, which is what MISO is for.
#pragma once

#include "kernels/common/dual.hpp"
#include "kernels/common/hd.hpp"
#include "kernels/common/jacobian.hpp"
#include "kernels/common/math.hpp"

namespace unicycle {

namespace km = ::miso::km;  // the MISO_HD math (sin, cos, clamp, ...) that also takes dual numbers

struct UnicycleTask {
  static constexpr int NX = 5, NU = 2, H = 20;
  static constexpr const char* kName = "unicycle";

  struct Params {
    double dt = 0.2;                      // s per control step
    double v_min = 0.0, v_max = 1.5;      // m/s
    double w_max = 1.5;                   // rad/s
    double q_pos = 0.05, q_final = 2.0;   // goal distance weights: stage, terminal
    double r_v = 0.01, r_w = 0.01;        // control effort
    double obstacle_radius = 0.5;         // m: what the violation (selection) measures
    double safety_radius = 0.7;           // m: where the cost's penalty starts
    double w_obstacle = 50.0;             // penalty weight: w * (safety_radius - distance)^2 inside
  };

  MISO_HD static bool is_angle(int i) { return i == 2; }

  template <class S>
  MISO_HD static void control_bounds(const Params& p, S* lb, S* ub) {
    lb[0] = S(p.v_min); ub[0] = S(p.v_max);
    lb[1] = S(-p.w_max); ub[1] = S(p.w_max);
  }

  template <class S>
  MISO_HD static void step(const Params& p, const S* x, const S* u, S* xn, S* u_applied) {
    const S v = km::clamp(u[0], p.v_min, p.v_max), w = km::clamp(u[1], -p.w_max, p.w_max);
    xn[0] = x[0] + S(p.dt) * v * km::cos(x[2]);
    xn[1] = x[1] + S(p.dt) * v * km::sin(x[2]);
    xn[2] = x[2] + S(p.dt) * w;
    xn[3] = x[3];
    xn[4] = x[4];
    if (u_applied) { u_applied[0] = u[0]; u_applied[1] = u[1]; }  // the clamp acts inside the physics
  }
  // No analytic Jacobians: forward-mode dual numbers through step() (kernels/common/jacobian.hpp).
  template <class S>
  MISO_HD static void step_jacobians(const Params& p, const S* x, const S* u, S* A, S* B) {
    miso::dual_step_jacobians<UnicycleTask>(p, x, u, A, B);
  }
  template <class S>
  MISO_HD static void linearize(const Params& p, const S* x, const S* u, S* A, S* B) { step_jacobians(p, x, u, A, B); }

  // Obstacle penalty phi = w e^2 with e = safety_radius - |p - o| (0 outside). Its gradient is
  // exact; its Hessian is the Gauss-Newton 2 w n n^T (n = de/d(px,py,ox,oy)), positive semi-definite.
  template <class S>
  MISO_HD static S obstacle_penalty(const Params& p, const S* x) {
    const S dx = x[0] - x[3], dy = x[1] - x[4];
    const S d = km::sqrt(dx * dx + dy * dy + S(1e-12));
    const S e = S(p.safety_radius) - d;
    return km::value(e) > 0 ? S(p.w_obstacle) * e * e : S(0);
  }
  template <class S>
  MISO_HD static void add_obstacle_derivatives(const Params& p, const S* x, S* lx, S* lxx) {
    const S dx = x[0] - x[3], dy = x[1] - x[4];
    const S d = km::sqrt(dx * dx + dy * dy + S(1e-12));
    const S e = S(p.safety_radius) - d;
    if (!(km::value(e) > 0)) return;
    const int idx[4] = {0, 1, 3, 4};
    const S n[4] = {-dx / d, -dy / d, dx / d, dy / d};  // de/d(px, py, ox, oy)
    for (int a = 0; a < 4; ++a) {
      lx[idx[a]] = lx[idx[a]] + S(2 * p.w_obstacle) * e * n[a];
      for (int b = 0; b < 4; ++b) lxx[idx[a] * NX + idx[b]] = lxx[idx[a] * NX + idx[b]] + S(2 * p.w_obstacle) * n[a] * n[b];
    }
  }

  //! Reference rows: (gx, gy, -, -, -), the goal broadcast; only the position is used.
  template <class S>
  MISO_HD static S stage_cost(const Params& p, int, const S* x, const S* u, const S* ref) {
    const S ex = x[0] - ref[0], ey = x[1] - ref[1];
    return S(0.5 * p.q_pos) * (ex * ex + ey * ey) + S(0.5 * p.r_v) * u[0] * u[0] + S(0.5 * p.r_w) * u[1] * u[1] +
           obstacle_penalty(p, x);
  }
  template <class S>
  MISO_HD static S terminal_cost(const Params& p, const S* x, const S* ref) {
    const S ex = x[0] - ref[0], ey = x[1] - ref[1];
    return S(0.5 * p.q_final) * (ex * ex + ey * ey) + obstacle_penalty(p, x);
  }
  template <class S>
  MISO_HD static void stage_cost_derivatives(const Params& p, int, const S* x, const S* u, const S* ref, S* lx, S* lu,
                                             S* lxx, S* luu, S* lux) {
    position_derivatives(p.q_pos, x, ref, lx, lxx);
    add_obstacle_derivatives(p, x, lx, lxx);
    lu[0] = S(p.r_v) * u[0];
    lu[1] = S(p.r_w) * u[1];
    luu[0] = S(p.r_v); luu[1] = S(0); luu[2] = S(0); luu[3] = S(p.r_w);
    for (int i = 0; i < NU * NX; ++i) lux[i] = S(0);
  }
  template <class S>
  MISO_HD static void terminal_cost_derivatives(const Params& p, const S* x, const S* ref, S* lx, S* lxx) {
    position_derivatives(p.q_final, x, ref, lx, lxx);
    add_obstacle_derivatives(p, x, lx, lxx);
  }

  //! The optional member a CostPlusViolation selection adds (kernels/tasks/violation.hpp): how far
  //! the trajectory enters the obstacle itself, summed over the states.
  template <class S>
  MISO_HD static S constraint_violation(const Params& p, const S* x /*(H+1,NX)*/, const S* /*u*/, const S* /*ref*/) {
    S v = S(0);
    for (int t = 0; t <= H; ++t) {
      const S* xt = x + t * NX;
      const S dx = xt[0] - xt[3], dy = xt[1] - xt[4];
      const S e = S(p.obstacle_radius) - km::sqrt(dx * dx + dy * dy);
      if (km::value(e) > 0) v = v + e;
    }
    return v;
  }

  template <class S>
  MISO_HD static void state_diff(const Params&, const S* a, const S* b, S* d) {
    for (int i = 0; i < NX; ++i) d[i] = a[i] - b[i];
    d[2] = km::wrap_angle(d[2]);
  }

 private:
  template <class S>
  MISO_HD static void position_derivatives(double q, const S* x, const S* ref, S* lx, S* lxx) {
    for (int i = 0; i < NX; ++i) {
      lx[i] = S(0);
      for (int j = 0; j < NX; ++j) lxx[i * NX + j] = S(0);
    }
    lx[0] = S(q) * (x[0] - ref[0]);
    lx[1] = S(q) * (x[1] - ref[1]);
    lxx[0] = S(q);
    lxx[NX + 1] = S(q);
  }
};

}  // namespace unicycle
