// Reacher: dm_control's two-link planar arm (spec/reference.md §6.2), as an analytic model built
// from the published geometry (spec/port.md): capsule links 0.12 m and 0.1 m, radius 0.01,
// density 1000, a finger sphere at 0.12 m on the hand, hinge damping 0.01, motor gear 0.05,
// controls in [-1, 1], 0.02 s semi-implicit Euler steps with implicit damping (MuJoCo's Euler),
// wrist limited to +-160 deg as MuJoCo limits it: a soft constraint (default solref/solimp) that
// acts from the angle at the start of a step, so a fast wrist passes 160 deg and, pushed into the
// stop with full torque, rests at about 164.75 deg. Observation (th1, th2, to_target_x, to_target_y, w1, w2).
// tests/host/tasks/reacher_mujoco_test.cpp steps the same arm in MuJoCo and bounds the difference.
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
    // The wrist limit's constraint, MuJoCo's defaults (margin 0; the timestep safety of MuJoCo's
    // "refsafe" flag: the time constant is max(solref[0], 2 dt) = 0.04 s here). solimp's power
    // must be a whole number (MuJoCo's default 2).
    double solref_timeconst = 0.02, solref_dampratio = 1.0;
    double solimp_dmin = 0.9, solimp_dmax = 0.95, solimp_width = 0.001, solimp_midpoint = 0.5, solimp_power = 2.0;
  };

  MISO_HD static bool is_angle(int) { return false; }  // qpos is not wrapped (unlimited shoulder)

  //! a^n for a whole n >= 0 (MuJoCo's power(): a for 1, a*a for 2).
  template <class W>
  MISO_HD static W whole_power(W a, int n) {
    if (n <= 0) return W(1.0);
    W r = a;
    for (int i = 1; i < n; ++i) r = r * a;
    return r;
  }

  template <class S>
  MISO_HD static void control_bounds(const Params& p, S* lb, S* ub) {
    lb[0] = lb[1] = S(-p.u_max); ub[0] = ub[1] = S(p.u_max);
  }

  template <class S>
  MISO_HD static void finger(const Params& p, S th1, S th2, S* xy) {
    xy[0] = S(p.arm_length) * km::cos(th1) + S(p.finger_offset) * km::cos(th1 + th2);
    xy[1] = S(p.arm_length) * km::sin(th1) + S(p.finger_offset) * km::sin(th1 + th2);
  }

  //! MuJoCo's impedance d(r) of a constraint violated by pos (solimp: dmin, dmax, width, midpoint, power).
  template <class W>
  MISO_HD static W impedance(const Params& p, W pos) {
    const double d0 = p.solimp_dmin, d1 = p.solimp_dmax, mid = p.solimp_midpoint;
    if (d0 == d1 || p.solimp_width <= 1e-15) return W(0.5 * (d0 + d1));
    W x = pos / p.solimp_width;
    if (km::value(x) < 0) x = -x;
    if (km::value(x) >= 1 || km::value(x) <= 0) return W(km::value(x) >= 1 ? d1 : d0);
    const int n = static_cast<int>(p.solimp_power);
    W y;
    if (n == 1) {
      y = x;
    } else if (km::value(x) <= mid) {  // y = a x^n, a = 1 / mid^(n-1)
      y = (1.0 / whole_power(mid, n - 1)) * whole_power(x, n);
    } else {                           // y = 1 - b (1 - x)^n, b = 1 / (1 - mid)^(n-1)
      y = 1.0 - (1.0 / whole_power(1.0 - mid, n - 1)) * whole_power(1.0 - x, n);
    }
    return d0 + y * (d1 - d0);
  }

  //! MuJoCo's diagonal approximation of the wrist row's inverse inertia (dof_invweight0: the
  //! wrist's entry of M^-1 at qpos0, th2 = 0), which scales the constraint's regularizer R.
  MISO_HD static double wrist_invweight0(const Params& p) {
    const double l1 = p.arm_length;
    const double m11 = p.i1 + p.m1 * p.c1 * p.c1 + p.i2 + p.m2 * (l1 * l1 + p.c2 * p.c2 + 2.0 * l1 * p.c2);
    const double m12 = p.i2 + p.m2 * (p.c2 * p.c2 + l1 * p.c2), m22 = p.i2 + p.m2 * p.c2 * p.c2;
    return m11 / (m11 * m22 - m12 * m12);
  }

  //! The generalized force of the wrist limit on the wrist (0 when the limit is not active), as
  //! MuJoCo's constraint solver finds it for the one row that can be active (contacts are disabled
  //! and the shoulder is unlimited, so the problem is one-dimensional and solved in closed form):
  //! the row is active when the wrist is past a limit at the start of the step, dist = side *
  //! (range_side - th2) < 0, with Jacobian J = -side on the wrist; its reference acceleration is
  //! aref = -b (J w2) - k d(dist) dist, b = 2 / (dmax tc), k = 1 / (dmax^2 tc^2 dampratio^2), and its
  //! regularizer R = (1 - d) / d * invweight0. The convex problem min 1/2 |qacc - qacc0|_M^2 +
  //! 1/2 R^-1 min(0, J qacc - aref)^2 then gives the force lambda = -jar0 / (R + J M^-1 J^T) >= 0
  //! when jar0 = J qacc0 - aref < 0, and J^T lambda acts on the wrist. acc2_smooth: the wrist's
  //! unconstrained acceleration (M^-1 f)_2; minv22: (M^-1)_22 at the current configuration.
  template <class W>
  MISO_HD static W wrist_limit_force(const Params& p, W th2, W w2, W acc2_smooth, W minv22) {
    for (int side = -1; side <= 1; side += 2) {
      const double sd = static_cast<double>(side);
      const W dist = sd * (sd * p.wrist_limit - th2);
      if (!(km::value(dist) < 0.0)) continue;
      const double jac = -sd;
      const double tc = p.solref_timeconst > 2.0 * p.dt ? p.solref_timeconst : 2.0 * p.dt;
      const double dmax = p.solimp_dmax, dr = p.solref_dampratio;
      const double k = 1.0 / (dmax * dmax * tc * tc * dr * dr), b = 2.0 / (dmax * tc);
      const W imp = impedance(p, dist);
      const W R = (1.0 - imp) * wrist_invweight0(p) / imp;
      const W aref = -b * (jac * w2) - k * imp * dist;
      const W jar = jac * acc2_smooth - aref;
      if (!(km::value(jar) < 0.0)) return W(0.0);
      return jac * (-jar / (R + minv22));
    }
    return W(0.0);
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
    W f2 = p.gear * u2 - hc * w1 * w1 - p.damping * w2;
    // The wrist limit, from the unconstrained accelerations M^-1 f.
    const W detm = m11 * m22 - m12 * m12;
    f2 = f2 + wrist_limit_force(p, th2, w2, (m11 * f2 - m12 * f1) / detm, m11 / detm);
    // Implicit damping: (M + dt D) qacc = f + J^T lambda.
    const W a11 = m11 + p.dt * p.damping, a22 = m22 + p.dt * p.damping, a12 = m12;
    const W det = a11 * a22 - a12 * a12;
    const W acc1 = (a22 * f1 - a12 * f2) / det, acc2 = (a11 * f2 - a12 * f1) / det;
    const W w1n = w1 + p.dt * acc1, w2n = w2 + p.dt * acc2;
    const W th1n = th1 + p.dt * w1n, th2n = th2 + p.dt * w2n;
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
