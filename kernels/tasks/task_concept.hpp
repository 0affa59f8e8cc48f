// The task concept: what every task (built-in or a user's) provides to the solvers, the Transformer's
// state loss and the CUDA kernels. All members are static; MISO_HD ones run on host and device.
//
//   static constexpr int NX, NU, H;      // state size, control size, horizon (H controls, H+1 states)
//   static constexpr const char* kName;  // registry name ("cartpole", ...)
//   struct Params { ... };               // POD: physics and cost constants, with the paper's defaults
//   template <class S> MISO_HD static void control_bounds(const Params&, S* lb /*(NU)*/, S* ub /*(NU)*/);
//   template <class S> MISO_HD static void step(const Params&, const S* x, const S* u, S* x_next,
//                                               S* u_applied /*(NU) or nullptr*/);
//       one control step; S may be float, double or Dual. u_applied receives the control as the
//       reference optimizer stores it: the input itself where bounds act inside the physics
//       (cart-pole, reacher, toy), the clipped and rate-limited input where the reference rewrites
//       it (driving). Costs are evaluated on u_applied.
//   template <class S> MISO_HD static void step_jacobians(const Params&, x, u, S* A, S* B);
//       the exact derivative of step (A: NX*NX, B: NX*NU, row-major); dual_step_jacobians<Task> is a
//       valid body. Checked against central differences in the tests.
//   template <class S> MISO_HD static void linearize(const Params&, x, u, S* A, S* B);
//       what the optimizers linearize with (equal to step_jacobians except where the reference
//       optimizer uses a modified model, e.g. nuPlan's minimum velocity for driving).
//   template <class S> MISO_HD static S stage_cost(const Params&, int t, x, u, const S* ref_t /*(NX)*/);
//   template <class S> MISO_HD static S terminal_cost(const Params&, x, const S* ref_H /*(NX)*/);
//       J = sum_{t<H} stage_cost(t, x_t, u_t, ref_t) + terminal_cost(x_H, ref_H).
//   template <class S> MISO_HD static void stage_cost_derivatives(const Params&, int t, x, u, ref_t,
//       S* lx /*(NX)*/, S* lu /*(NU)*/, S* lxx /*(NX,NX)*/, S* luu /*(NU,NU)*/, S* lux /*(NU,NX)*/);
//   template <class S> MISO_HD static void terminal_cost_derivatives(const Params&, x, ref_H, S* lx, S* lxx);
//       gradients exact; Hessians exact where the cost is convex quadratic, otherwise a positive
//       semi-definite model (documented per task) so that DDP/iLQR subproblems stay convex.
//   template <class S> MISO_HD static void state_diff(const Params&, const S* a, const S* b, S* d);
//       a - b with angular components wrapped into [-pi, pi).
//   MISO_HD static bool is_angle(int i);   // which state components are angles
//   static constexpr bool kRunsOnLanes = true;   // optional: the CPU runs iLQR on eight candidates at
//       once (miso/solvers/ilqr_lanes.hpp) with S = km::Lanes<8> (kernels/common/lanes.hpp). Declare it
//       only if the templated members compile for Lanes: no branch on a value (use km::clamp,
//       km::floor_magnitude, ...), no double mixed into S arithmetic (write S(c)).
//
// A problem instance psi is (x0 (NX), ref ((H+1) x NX)): tasks with a fixed goal broadcast it to
// every row, tracking tasks store the reference trajectory.
#pragma once
