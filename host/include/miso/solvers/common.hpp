// Pieces every single-candidate solver shares: the rollout that defines a candidate's cost (from
// kernels/solvers/rollout.hpp, which the GPU calls too), the wall-clock deadline, and the
// per-candidate context (RNG stream ids for MPPI and CEM).
#pragma once

#include <chrono>
#include <cstdint>

#include "kernels/solvers/rollout.hpp"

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

//! The cost every solver and Λ uses (host::rollout), the cost of a given trajectory, and the
//! finiteness test of the divergence fallback: one definition for both backends, kernels/solvers/rollout.hpp.
using ::miso::contract::all_finite;
using ::miso::contract::rollout;
using ::miso::contract::trajectory_cost;

}  // namespace miso::host
