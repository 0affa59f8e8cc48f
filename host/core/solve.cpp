// miso::solve and friends (miso/solve.hpp): validation, then the registered task's solve (its CPU
// driver is miso/solvers/solve_task.hpp, instantiated by miso/register_task.hpp). float and double.
#include "miso/solve.hpp"

#include <cmath>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

Backend parse_backend(const std::string& name) {
  if (name == "cpu") return Backend::Cpu;
  if (name == "cuda") return Backend::Cuda;
  throw Error("unknown backend '" + name + "' (expected cpu or cuda)");
}

std::string backend_name(Backend b) { return b == Backend::Cuda ? "cuda" : "cpu"; }

template <class S>
static void validate_batch(const ProblemBatch<S>& pb, const TaskShape& sh) {
  MISO_CHECK(pb.B >= 1, "problem batch: B must be >= 1 (got ", pb.B, ")");
  MISO_CHECK(pb.x0.size() == static_cast<size_t>(pb.B) * sh.nx, "problem batch: x0 has ", pb.x0.size(),
             " values, expected B*NX = ", pb.B, "*", sh.nx);
  MISO_CHECK(pb.reference.size() == static_cast<size_t>(pb.B) * (sh.horizon + 1) * sh.nx, "problem batch: reference has ",
             pb.reference.size(), " values, expected B*(H+1)*NX = ", pb.B, "*", sh.horizon + 1, "*", sh.nx);
  MISO_CHECK(pb.ids.empty() || pb.ids.size() == static_cast<size_t>(pb.B), "problem batch: ids has ", pb.ids.size(),
             " entries, expected B = ", pb.B, " (or none)");
  for (size_t i = 0; i < pb.x0.size(); ++i)
    MISO_CHECK(std::isfinite(double(pb.x0[i])), "problem ", i / sh.nx, ": state[", i % sh.nx, "] is not finite (", pb.x0[i], ")");
  const size_t per = static_cast<size_t>(sh.horizon + 1) * sh.nx;
  for (size_t i = 0; i < pb.reference.size(); ++i)
    MISO_CHECK(std::isfinite(double(pb.reference[i])), "problem ", i / per, ": reference[", (i % per) / sh.nx, "][",
               i % sh.nx, "] is not finite (", pb.reference[i], ")");
}

template <class S>
void validate(const ProblemBatch<S>& pb) {
  validate_batch(pb, task_shape(pb.task));
}

template <class S>
static void check_candidates(const ProblemBatch<S>& pb, const TaskShape& sh, const S* candidates, int K) {
  MISO_CHECK(K >= 1, "K must be >= 1 (got ", K, ")");
  MISO_CHECK(candidates != nullptr, "candidates pointer is null");
  const size_t per = static_cast<size_t>(sh.horizon) * sh.nu, n = static_cast<size_t>(pb.B) * K * per;
  for (size_t i = 0; i < n; ++i)
    MISO_CHECK(std::isfinite(double(candidates[i])), "problem ", i / (K * per), ", candidate ", (i / per) % K, ": control[",
               (i % per) / sh.nu, "][", i % sh.nu, "] is not finite (", candidates[i], ")");
}

template <class S>
void validate_candidates(const ProblemBatch<S>& pb, const S* candidates, int K) {
  check_candidates(pb, task_shape(pb.task), candidates, K);
}

template <class S>
SolveResult<S> solve(const ProblemBatch<S>& pb, const S* candidates, int K, const SolverOptions& options, Mode mode,
                     const Selection<S>& selection, Backend backend) {
  const TaskEntry& task = find_task(pb.task);
  validate_batch(pb, task.shape);
  check_candidates(pb, task.shape, candidates, K);
  validate(options, task.shape.nx, task.shape.nu);
  MISO_CHECK(selection.kind != Selection<S>::Kind::Custom || static_cast<bool>(selection.score),
             "custom selection needs a score function");
  MISO_CHECK(std::isfinite(selection.beta) && selection.beta >= 0, "selection beta must be finite and >= 0");
  if (backend == Backend::Cuda) {  // the task's slot, filled from above by cuda/ (TaskEntry::cuda_solve_f)
    if (const TaskSolveFn<S> f = task.template cuda_solve<S>()) return f(pb, candidates, K, options, mode, selection);
    throw Error("task '" + pb.task + "' has no CUDA solve: build miso with CUDA and call miso::cuda::register_backend() "
                "(built-in tasks) or miso::cuda::register_task<Task>() (cuda/register_task.cuh, your own), or use backend cpu");
  }
  return task.template solve<S>()(pb, candidates, K, options, mode, selection);
}

template <class S>
void evaluate_candidates(const ProblemBatch<S>& pb, const S* candidates, int K, S* states, S* costs) {
  const TaskEntry& task = find_task(pb.task);
  validate_batch(pb, task.shape);
  check_candidates(pb, task.shape, candidates, K);
  task.template rollout<S>()(pb, candidates, K, states, costs);
}

#define MISO_INSTANTIATE_SOLVE(S)                                                                              \
  template void validate<S>(const ProblemBatch<S>&);                                                          \
  template void validate_candidates<S>(const ProblemBatch<S>&, const S*, int);                                \
  template SolveResult<S> solve<S>(const ProblemBatch<S>&, const S*, int, const SolverOptions&, Mode,         \
                                   const Selection<S>&, Backend);                                             \
  template void evaluate_candidates<S>(const ProblemBatch<S>&, const S*, int, S*, S*);
MISO_INSTANTIATE_SOLVE(float)
MISO_INSTANTIATE_SOLVE(double)
#undef MISO_INSTANTIATE_SOLVE

}  // namespace miso
