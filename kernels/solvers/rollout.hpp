// The cost that defines a candidate, written once for both backends: roll a control sequence
// through the task from x0 and sum J = Σ_t ℓ_t(x_t, ũ_t) + φ(x_H) over the applied controls ũ,
// and all_finite, the test that drops a diverged candidate. The CPU (miso/solvers/common.hpp) and
// the GPU (cuda/solvers/device_common.cuh) call these very functions, so every solver, Λ and the
// divergence fallback see the same J from the same arithmetic on both.
#pragma once

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"

namespace miso::contract {

//! Roll u (H,NU) through the task from x0; writes the applied controls to u_applied (may alias u)
//! and the states to x ((H+1),NX); returns J. This is the cost every solver and Λ uses.
template <class Task, class S>
MISO_HD S rollout(const typename Task::Params& p, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/,
                  const S* u /*(H,NU)*/, S* u_applied /*(H,NU)*/, S* x /*((H+1),NX)*/) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  for (int i = 0; i < NX; ++i) x[i] = x0[i];
  S J = S(0);
  for (int t = 0; t < H; ++t) {
    S ua[NU];
    Task::template step<S>(p, x + t * NX, u + t * NU, x + (t + 1) * NX, ua);
    for (int j = 0; j < NU; ++j) u_applied[t * NU + j] = ua[j];
    J += Task::template stage_cost<S>(p, t, x + t * NX, ua, ref + t * NX);
  }
  J += Task::template terminal_cost<S>(p, x + H * NX, ref + H * NX);
  return J;
}

//! J of a given trajectory (no re-simulation): Σ_t ℓ_t(x_t, u_t) + φ(x_H).
template <class Task, class S>
MISO_HD S trajectory_cost(const typename Task::Params& p, const S* x /*((H+1),NX)*/, const S* u /*(H,NU)*/,
                          const S* ref /*((H+1),NX)*/) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  S J = S(0);
  for (int t = 0; t < H; ++t) J += Task::template stage_cost<S>(p, t, x + t * NX, u + t * NU, ref + t * NX);
  return J + Task::template terminal_cost<S>(p, x + H * NX, ref + H * NX);
}

//! True when none of a[0..n) is NaN or ±inf.
template <class S>
MISO_HD bool all_finite(const S* a, int n) {
  for (int i = 0; i < n; ++i)
    if (!km::isfinite(a[i])) return false;
  return true;
}

}  // namespace miso::contract
