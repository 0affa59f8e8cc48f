// Pieces every single-candidate solver shares: the rollout that defines a candidate's cost, the
// wall-clock deadline, and the per-candidate context (RNG stream ids for MPPI).
#pragma once

#include <chrono>
#include <cstdint>

#include "kernels/common/math.hpp"

namespace miso::host {

struct Deadline {
  bool active = false;
  std::chrono::steady_clock::time_point at{};
  static Deadline after_ms(double ms) {
    Deadline d;
    if (ms > 0) {
      d.active = true;
      d.at = std::chrono::steady_clock::now() + std::chrono::microseconds(static_cast<long long>(ms * 1000.0));
    }
    return d;
  }
  bool passed() const { return active && std::chrono::steady_clock::now() >= at; }
};

//! Identifies one candidate of one problem, so counter-based noise does not depend on batch layout.
struct CandidateContext {
  std::uint32_t problem_id = 0;
  std::uint32_t candidate = 0;
  Deadline deadline;
};

//! Roll u (H,NU) through the task from x0; writes the applied controls to u_applied (may alias u)
//! and the states to x ((H+1),NX); returns J. This is the cost every solver and Λ uses.
template <class Task, class S>
S rollout(const typename Task::Params& p, const S* x0 /*(NX)*/, const S* ref /*((H+1),NX)*/,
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

//! Cost of a given trajectory (no re-simulation).
template <class Task, class S>
S trajectory_cost(const typename Task::Params& p, const S* x /*((H+1),NX)*/, const S* u /*(H,NU)*/,
                  const S* ref /*((H+1),NX)*/) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  S J = S(0);
  for (int t = 0; t < H; ++t) J += Task::template stage_cost<S>(p, t, x + t * NX, u + t * NU, ref + t * NX);
  return J + Task::template terminal_cost<S>(p, x + H * NX, ref + H * NX);
}

template <class S>
bool all_finite(const S* a, int n) {
  for (int i = 0; i < n; ++i)
    if (!km::isfinite(a[i])) return false;
  return true;
}

}  // namespace miso::host
