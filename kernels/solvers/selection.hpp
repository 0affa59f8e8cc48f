// Λ, the selection function, written once for both backends: a candidate's score (J, or
// J + β·violation) and the argmin step over the K candidates of a problem (visited in index
// order: ties go to the lowest index, a non-finite cost or score is never chosen, -1 when none
// is). miso/solvers/solve_task.hpp (select_candidate) and cuda/solvers/solve_impl.cuh
// (select_kernel) both call these; a CPU-only custom score goes through the same argmin step.
#pragma once

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"

namespace miso::contract {

//! Λ's score of a candidate with cost J and violation (kernels/tasks/violation.hpp): J under
//! MinCost, J + beta * violation under CostPlusViolation.
MISO_HD double selection_score(double cost, bool cost_plus_violation, double beta, double violation) {
  return cost_plus_violation ? cost + beta * violation : cost;
}

//! Whether a candidate with this cost enters Λ at all (a dropped or diverged one has +inf).
MISO_HD bool selection_eligible(double cost) { return km::isfinite(cost); }

//! One argmin step: candidate k with score s replaces (*best, *best_score) when s is finite and
//! strictly below the best so far. Start from *best = -1.
MISO_HD void selection_step(int k, double s, int* best, double* best_score) {
  if (km::isfinite(s) && (*best < 0 || s < *best_score)) {
    *best = k;
    *best_score = s;
  }
}

}  // namespace miso::contract
