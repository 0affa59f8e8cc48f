// Driving: nuPlan's iLQR tracking model (spec/reference.md §6.3). Discrete kinematic bicycle about
// the rear axle, state z = (x, y, heading, v, steering), control (accel, steering rate), dt = 0.2 s,
// tracking cost with no 1/2 factor. Also the closed-loop plant: nuPlan's two-stage controller's
// low-pass kinematic bicycle at 0.1 s (a different model from the tracker's, on purpose).
#pragma once

#include "kernels/common/dual.hpp"
#include "kernels/common/hd.hpp"
#include "kernels/common/jacobian.hpp"
#include "kernels/common/math.hpp"

namespace miso {

struct DrivingTask {
  static constexpr int NX = 5, NU = 2, H = 40;  // 41 reference rows at 0.2 s
  static constexpr const char* kName = "driving";
  static constexpr bool kRunsOnLanes = true;  // CPU iLQR eight candidates at once (miso/solvers/ilqr_lanes.hpp)

  struct Params {
    double dt = 0.2;
    double wheelbase = 3.089;               // Pacifica
    double max_accel = 3.0;                 // |a| <= 3 m/s^2
    double max_steering_rate = 0.5;         // |steering rate| <= 0.5 rad/s
    double max_steering_angle = 1.047197;   // |steering| <= 60 deg
    double min_velocity_linearization = 0.01;
    double q[NX] = {1.0, 1.0, 10.0, 0.0, 0.0};  // state_cost_diagonal
    double r[NU] = {1.0, 10.0};                 // input_cost_diagonal
  };

  MISO_HD static bool is_angle(int i) { return i == 2; }

  template <class S>
  MISO_HD static void control_bounds(const Params& p, S* lb, S* ub) {
    lb[0] = S(-p.max_accel); ub[0] = S(p.max_accel);
    lb[1] = S(-p.max_steering_rate); ub[1] = S(p.max_steering_rate);
  }

  //! nuPlan's forward dynamics: clip inputs, Euler step, clip steering, and report the applied rate.
  template <class S>
  MISO_HD static void step(const Params& p, const S* z, const S* u, S* z_next, S* u_applied) {
    const S a = km::clamp(u[0], -p.max_accel, p.max_accel);
    const S rate = km::clamp(u[1], -p.max_steering_rate, p.max_steering_rate);
    const S h = z[2], v = z[3], delta = z[4];
    z_next[0] = z[0] + v * km::cos(h) * S(p.dt);
    z_next[1] = z[1] + v * km::sin(h) * S(p.dt);
    z_next[2] = km::wrap_angle(h + v * km::tan(delta) / S(p.wheelbase) * S(p.dt));
    z_next[3] = v + a * S(p.dt);
    const S delta_next = km::clamp(delta + rate * S(p.dt), -p.max_steering_angle, p.max_steering_angle);
    z_next[4] = delta_next;
    if (u_applied) {
      u_applied[0] = a;
      u_applied[1] = (delta_next - delta) / S(p.dt);
    }
  }

  template <class S>
  MISO_HD static void step_jacobians(const Params& p, const S* x, const S* u, S* A, S* B) {
    dual_step_jacobians<DrivingTask>(p, x, u, A, B);
  }

  //! nuPlan's linearization: at the pre-step state, clipping ignored, |v| floored at
  //! min_velocity_linearization (keeps steering controllable at standstill).
  template <class S>
  MISO_HD static void linearize(const Params& p, const S* z, const S*, S* A, S* B) {
    const S v = km::floor_magnitude(z[3], p.min_velocity_linearization);
    const S h = z[2], delta = z[4], dt = S(p.dt), L = S(p.wheelbase);
    for (int i = 0; i < NX * NX; ++i) A[i] = S(0);
    for (int i = 0; i < NX * NU; ++i) B[i] = S(0);
    for (int i = 0; i < NX; ++i) A[i * NX + i] = S(1);
    const S cd = km::cos(delta);
    A[0 * NX + 2] = -v * km::sin(h) * dt;
    A[0 * NX + 3] = km::cos(h) * dt;
    A[1 * NX + 2] = v * km::cos(h) * dt;
    A[1 * NX + 3] = km::sin(h) * dt;
    A[2 * NX + 3] = km::tan(delta) / L * dt;
    A[2 * NX + 4] = v * dt / (L * cd * cd);
    B[3 * NU + 0] = dt;
    B[4 * NU + 1] = dt;
  }

  template <class S>
  MISO_HD static S tracking_error_cost(const Params& p, const S* z, const S* ref) {
    S c = S(0);
    for (int i = 0; i < NX; ++i) {
      S e = z[i] - ref[i];
      if (i == 2) e = km::wrap_angle(e);
      c = c + S(p.q[i]) * e * e;
    }
    return c;
  }
  template <class S>
  MISO_HD static S stage_cost(const Params& p, int, const S* z, const S* u, const S* ref) {
    return tracking_error_cost(p, z, ref) + S(p.r[0]) * u[0] * u[0] + S(p.r[1]) * u[1] * u[1];
  }
  template <class S>
  MISO_HD static S terminal_cost(const Params& p, const S* z, const S* ref) { return tracking_error_cost(p, z, ref); }

  template <class S>
  MISO_HD static void terminal_cost_derivatives(const Params& p, const S* z, const S* ref, S* lx, S* lxx) {
    for (int i = 0; i < NX; ++i) {
      S e = z[i] - ref[i];
      if (i == 2) e = km::wrap_angle(e);
      lx[i] = S(2 * p.q[i]) * e;
      for (int j = 0; j < NX; ++j) lxx[i * NX + j] = i == j ? S(2 * p.q[i]) : S(0);
    }
  }
  template <class S>
  MISO_HD static void stage_cost_derivatives(const Params& p, int, const S* z, const S* u, const S* ref,
                                             S* lx, S* lu, S* lxx, S* luu, S* lux) {
    terminal_cost_derivatives(p, z, ref, lx, lxx);
    for (int j = 0; j < NU; ++j) {
      lu[j] = S(2 * p.r[j]) * u[j];
      for (int k = 0; k < NU; ++k) luu[j * NU + k] = j == k ? S(2 * p.r[j]) : S(0);
      for (int i = 0; i < NX; ++i) lux[j * NX + i] = S(0);
    }
  }

  template <class S>
  MISO_HD static void state_diff(const Params&, const S* a, const S* b, S* d) {
    for (int i = 0; i < NX; ++i) d[i] = a[i] - b[i];
    d[2] = km::wrap_angle(d[2]);
    d[4] = km::wrap_angle(d[4]);  // port.md's fix of the reference's state loss; a no-op within +-60 deg
  }
};

//! The closed-loop plant: nuPlan's two-stage controller with its low-pass kinematic bicycle.
struct DrivingPlant {
  static constexpr int NP = 6;  // (x, y, heading, v, steering, filtered accel)
  struct Params {
    double dt = 0.1;                        // simulation step
    double wheelbase = 3.089;
    double accel_time_constant = 0.2;
    double steering_angle_time_constant = 0.05;
    double max_steering_angle = 1.047197551196598;  // pi/3
  };

  //! One simulation step under the tracker's command (accel, steering rate).
  template <class S>
  MISO_HD static void step(const Params& p, const S* s /*(NP)*/, const S* cmd /*(2)*/, S* s_next /*(NP)*/) {
    const S dt = S(p.dt);
    const S accel = s[5] + dt / (dt + S(p.accel_time_constant)) * (cmd[0] - s[5]);
    const S delta = s[4];
    const S delta_ideal = delta + dt * cmd[1];
    const S delta_filtered = delta + dt / (dt + S(p.steering_angle_time_constant)) * (delta_ideal - delta);
    const S rate = (delta_filtered - delta) / dt;
    const S h = s[2], v = s[3];
    s_next[0] = s[0] + dt * v * km::cos(h);
    s_next[1] = s[1] + dt * v * km::sin(h);
    s_next[2] = km::wrap_angle(h + dt * v * km::tan(delta) / S(p.wheelbase));
    s_next[3] = v + dt * accel;
    s_next[4] = km::clamp(delta + dt * rate, -p.max_steering_angle, p.max_steering_angle);
    s_next[5] = accel;
  }
};

}  // namespace miso
