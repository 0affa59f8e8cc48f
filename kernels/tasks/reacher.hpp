// Reacher: dm_control's two-link planar arm (spec/reference.md §6.2), as an analytic model built
// from the published geometry (spec/port.md): capsule links 0.12 m and 0.1 m, radius 0.01,
// density 1000, a finger sphere at 0.12 m on the hand, hinge damping 0.01, motor gear 0.05,
// controls in [-1, 1], 0.02 s semi-implicit Euler steps with implicit damping (MuJoCo's Euler),
// wrist limited to +-160 deg (a hard stop). Observation (th1, th2, to_target_x, to_target_y, w1, w2).
#pragma once

#include "kernels/common/dual.hpp"
#include "kernels/common/hd.hpp"
#include "kernels/common/jacobian.hpp"
#include "kernels/common/math.hpp"

namespace miso {

struct ReacherTask {
  static constexpr int NX = 6, NU = 2, H = 10;
  static constexpr const char* kName = "reacher";

  struct Params {
    double dt = 0.02, damping = 0.01, gear = 0.05, u_max = 1.0;
    double wrist_limit = 160.0 * km::kPi / 180.0;
    double arm_length = 0.12;         // shoulder to wrist
    double finger_offset = 0.12;      // wrist to finger (hand capsule 0.1 + 2 radii)
    // Rigid-body constants of the two links (from capsules of radius 0.01 at density 1000):
    // masses, centre-of-mass distance from each link's joint, inertia about the centre of mass.
    double m1 = 0.041887902047863905, c1 = 0.06, i1 = 6.33135639453463e-05;
    double m2 = 0.039793506945470714, c2 = 0.05736842105263158, i2 = 5.7707750106809154e-05;
    double cost_smoothing = 0.01;     // metres: curvature model of the distance cost near 0
  };

  MISO_HD static bool is_angle(int) { return false; }  // qpos is not wrapped (unlimited shoulder)

  template <class S>
  MISO_HD static void control_bounds(const Params& p, S* lb, S* ub) {
    lb[0] = lb[1] = S(-p.u_max); ub[0] = ub[1] = S(p.u_max);
  }

  template <class S>
  MISO_HD static void finger(const Params& p, S th1, S th2, S* xy) {
    xy[0] = S(p.arm_length) * km::cos(th1) + S(p.finger_offset) * km::cos(th1 + th2);
    xy[1] = S(p.arm_length) * km::sin(th1) + S(p.finger_offset) * km::sin(th1 + th2);
  }

  template <class S>
  MISO_HD static void step(const Params& p, const S* s, const S* u, S* s_next, S* u_applied) {
    using W = Wide<S>;
    const W u1 = km::clamp(W(u[0]), -p.u_max, p.u_max), u2 = km::clamp(W(u[1]), -p.u_max, p.u_max);
    const W th1 = W(s[0]), th2 = W(s[1]), w1 = W(s[4]), w2 = W(s[5]);
    const double l1 = p.arm_length;
    const W c = km::cos(th2), sn = km::sin(th2);
    const W m11 = p.i1 + p.m1 * p.c1 * p.c1 + p.i2 + p.m2 * (l1 * l1 + p.c2 * p.c2 + 2.0 * l1 * p.c2 * c);
    const W m12 = p.i2 + p.m2 * (p.c2 * p.c2 + l1 * p.c2 * c);
    const W m22 = W(p.i2 + p.m2 * p.c2 * p.c2);
    const W hc = p.m2 * l1 * p.c2 * sn;
    // Generalized forces: motors, Coriolis/centrifugal, joint damping.
    const W f1 = p.gear * u1 + hc * (2.0 * w1 * w2 + w2 * w2) - p.damping * w1;
    const W f2 = p.gear * u2 - hc * w1 * w1 - p.damping * w2;
    // Implicit damping: (M + dt D) qacc = f.
    const W a11 = m11 + p.dt * p.damping, a22 = m22 + p.dt * p.damping, a12 = m12;
    const W det = a11 * a22 - a12 * a12;
    const W acc1 = (a22 * f1 - a12 * f2) / det, acc2 = (a11 * f2 - a12 * f1) / det;
    const W w1n = w1 + p.dt * acc1;
    W w2n = w2 + p.dt * acc2;
    const W th1n = th1 + p.dt * w1n;
    W th2n = th2 + p.dt * w2n;
    if (km::value(th2n) > p.wrist_limit) { th2n = W(p.wrist_limit); if (km::value(w2n) > 0) w2n = W(0.0); }
    if (km::value(th2n) < -p.wrist_limit) { th2n = W(-p.wrist_limit); if (km::value(w2n) < 0) w2n = W(0.0); }
    W p0[2], p1[2];
    finger<W>(p, th1, th2, p0);
    finger<W>(p, th1n, th2n, p1);
    s_next[0] = S(th1n); s_next[1] = S(th2n);
    s_next[2] = S(W(s[2]) + p0[0] - p1[0]);
    s_next[3] = S(W(s[3]) + p0[1] - p1[1]);
    s_next[4] = S(w1n); s_next[5] = S(w2n);
    if (u_applied) { u_applied[0] = u[0]; u_applied[1] = u[1]; }  // ctrllimited clamps inside the physics
  }

  template <class S>
  MISO_HD static void step_jacobians(const Params& p, const S* x, const S* u, S* A, S* B) {
    dual_step_jacobians<ReacherTask>(p, x, u, A, B);
  }
  template <class S>
  MISO_HD static void linearize(const Params& p, const S* x, const S* u, S* A, S* B) { step_jacobians(p, x, u, A, B); }

  //! c(s) = finger-to-target distance; no control cost.
  template <class S>
  MISO_HD static S distance(const S* s) { return km::sqrt(s[2] * s[2] + s[3] * s[3]); }
  template <class S>
  MISO_HD static S stage_cost(const Params&, int, const S* s, const S*, const S*) { return distance(s); }
  template <class S>
  MISO_HD static S terminal_cost(const Params&, const S* s, const S*) { return distance(s); }

  //! Exact gradient (0 at the target); Hessian of sqrt(d^2 + eps^2), positive definite in (tx, ty).
  template <class S>
  MISO_HD static void terminal_cost_derivatives(const Params& p, const S* s, const S*, S* lx, S* lxx) {
    for (int i = 0; i < NX; ++i) { lx[i] = S(0); for (int j = 0; j < NX; ++j) lxx[i * NX + j] = S(0); }
    const S d = distance(s);
    if (km::value(d) > 0) { lx[2] = s[2] / d; lx[3] = s[3] / d; }
    const S e2 = S(p.cost_smoothing * p.cost_smoothing);
    const S r = km::sqrt(d * d + e2), r3 = r * r * r;
    lxx[2 * NX + 2] = S(1) / r - s[2] * s[2] / r3;
    lxx[3 * NX + 3] = S(1) / r - s[3] * s[3] / r3;
    lxx[2 * NX + 3] = lxx[3 * NX + 2] = -s[2] * s[3] / r3;
  }
  template <class S>
  MISO_HD static void stage_cost_derivatives(const Params& p, int, const S* s, const S*, const S* ref,
                                             S* lx, S* lu, S* lxx, S* luu, S* lux) {
    terminal_cost_derivatives(p, s, ref, lx, lxx);
    for (int j = 0; j < NU; ++j) { lu[j] = S(0); for (int k = 0; k < NU; ++k) luu[j * NU + k] = S(0); }
    for (int i = 0; i < NU * NX; ++i) lux[i] = S(0);
  }
  template <class S>
  MISO_HD static void state_diff(const Params&, const S* a, const S* b, S* d) {
    for (int i = 0; i < NX; ++i) d[i] = a[i] - b[i];
  }
};

}  // namespace miso
