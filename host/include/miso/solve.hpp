// The batched solve API: B problems of one task x K candidate initial solutions in, refined
// candidates and the selected one per problem out (DESIGN.md "Solvers", "Selection").
// Shapes: controls (B,K,H,NU), states (B,K,H+1,NX), row-major; NX, NU, H from task_shape(task).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "miso/options.hpp"

namespace miso {

enum class Backend { Cpu, Cuda };
Backend parse_backend(const std::string& name);  //!< "cpu" | "cuda"
std::string backend_name(Backend b);

//! B problem instances psi = (x0, reference) of one task.
template <class S>
struct ProblemBatch {
  std::string task;
  int B = 0;
  std::vector<S> x0;                 //!< (B, NX) current states
  std::vector<S> reference;          //!< (B, H+1, NX) goal broadcast per row, or the reference trajectory
  std::vector<std::uint32_t> ids;    //!< (B) RNG stream id per problem (MPPI noise); empty: 0..B-1
};

//! What a selection function sees of one candidate.
template <class S>
struct CandidateView {
  int problem = 0, candidate = 0;
  const S* controls = nullptr;       //!< (H, NU)
  const S* states = nullptr;         //!< (H+1, NX)
  double cost = 0;                   //!< J
  double violation = 0;              //!< distance of the controls outside the control box, summed, plus
                                     //!< the task's constraint_violation where it has one (kernels/tasks/violation.hpp)
};

//! Λ: argmin of a score over the candidates. MinCost: J. CostPlusViolation: J + beta * violation.
//! Custom: any callable (CPU only); lower is better, non-finite scores are never selected.
template <class S>
struct Selection {
  enum class Kind { MinCost, CostPlusViolation, Custom } kind = Kind::MinCost;
  double beta = 0;
  std::function<double(const CandidateView<S>&)> score;
};

//! beta == 0: MinCost; beta > 0: CostPlusViolation with that beta.
template <class S>
Selection<S> violation_selection(double beta) {
  Selection<S> s;
  if (beta > 0) {
    s.kind = Selection<S>::Kind::CostPlusViolation;
    s.beta = beta;
  }
  return s;
}

template <class S>
struct SolveResult {
  int B = 0, K = 0, H = 0, nx = 0, nu = 0;
  std::vector<S> controls;           //!< (B,K,H,NU) refined (single mode: only the selected is refined)
  std::vector<S> states;             //!< (B,K,H+1,NX)
  std::vector<S> cost;               //!< (B,K) J of controls/states; +inf marks a dropped candidate (its
                                     //!< own rollout was not finite; states zeroed), never selected
  std::vector<S> initial_cost;       //!< (B,K) J of the initial candidate (its rollout from x0)
  std::vector<int> iterations;       //!< (B,K) optimizer iterations run (0 if not refined)
  std::vector<std::uint8_t> diverged;//!< (B,K) 1 if the optimizer produced NaN/Inf (result = initial rollout)
                                     //!< or the candidate's own rollout was not finite (cost +inf)
  std::vector<int> selected;         //!< (B) index of the chosen candidate
  //! Every array sized for (B, K) candidates of horizon H; iterations and diverged 0, selected -1.
  static SolveResult sized(int B, int K, int H, int nx, int nu) {
    SolveResult r;
    r.B = B; r.K = K; r.H = H; r.nx = nx; r.nu = nu;
    const size_t n = static_cast<size_t>(B) * K;
    r.controls.resize(n * H * nu);
    r.states.resize(n * (H + 1) * nx);
    r.cost.resize(n);
    r.initial_cost.resize(n);
    r.iterations.assign(n, 0);
    r.diverged.assign(n, 0);
    r.selected.assign(B, -1);
    return r;
  }
  S selected_cost(int b) const { return cost[b * K + selected[b]]; }
  const S* selected_controls(int b) const { return controls.data() + (static_cast<size_t>(b) * K + selected[b]) * H * nu; }
  const S* selected_states(int b) const { return states.data() + (static_cast<size_t>(b) * K + selected[b]) * (H + 1) * nx; }
};

/**
 * @brief Solve B problems from K candidates each.
 * Single mode: Λ on the initial candidates, one optimizer run from the chosen one per problem.
 * Multiple mode: the optimizer runs from every candidate (OpenMP over B*K), Λ on the results.
 * Candidates are validated (finite, right size); a candidate whose optimizer output is not finite
 * is replaced by its initial rollout and flagged in `diverged`, so no NaN leaves the call.
 * Solving a batch equals solving each problem alone (same ids) bit for bit on the CPU.
 * @param candidates (B, K, H, NU) initial control sequences in physical units.
 */
template <class S>
SolveResult<S> solve(const ProblemBatch<S>& problems, const S* candidates, int K, const SolverOptions& options,
                     Mode mode, const Selection<S>& selection = {}, Backend backend = Backend::Cpu);

//! Rolls each candidate from its problem's x0: states (B,K,H+1,NX) and costs (B,K). No optimizer.
template <class S>
void evaluate_candidates(const ProblemBatch<S>& problems, const S* candidates /*(B,K,H,NU)*/, int K,
                         S* states /*(B,K,H+1,NX)*/, S* costs /*(B,K)*/);

//! Throws miso::Error naming the field unless the batch is consistent with its task and finite.
template <class S>
void validate(const ProblemBatch<S>& problems);

//! Throws miso::Error naming the first control that is not finite ("problem b, candidate k: control[t][j]"),
//! or K < 1: solve's check of its candidates (B, K, H, NU) for the batch's task.
template <class S>
void validate_candidates(const ProblemBatch<S>& problems, const S* candidates, int K);

}  // namespace miso
