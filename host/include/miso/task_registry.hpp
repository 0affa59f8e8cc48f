// Tasks by name, at run time. Every `miso` subcommand, the solve API, datagen, training and
// evaluation look a task up here; the four built-in tasks are registered exactly like a user's
// (host/tasks/builtin_tasks.cpp), with miso::register_task<Task>() from miso/register_task.hpp.
// The guide: python_free_tools/examples/WRITING_A_TASK.md.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "miso/environment.hpp"
#include "miso/options.hpp"
#include "miso/solve.hpp"

namespace miso {

namespace nn {
struct LossTerms;
struct LossWeights;
enum class LossKind;
}  // namespace nn

//! Sizes of a task.
struct TaskShape {
  int nx = 0, nu = 0, horizon = 0;  //!< horizon H: H controls, H+1 states
};

//! How a problem file gives the reference ((H+1) x NX rows) of a problem (miso/problem_file.hpp).
enum class ReferenceFormat {
  Goal,           //!< "goal" (NX): broadcast to every row; "reference" also accepted
  Trajectory,     //!< "reference" ((H+1) x NX) is required
  GoalOrNothing,  //!< "goal"/"reference", or neither: the reference is zero (the cost ignores it)
};

//! The per-task defaults of the paper's tables, and the few task-level choices of the pipeline.
struct TaskTraits {
  std::string description;                  //!< one line for `--help` and errors
  Optimizer optimizer = Optimizer::BoxDdp;  //!< the default optimizer (the paper's for built-ins)
  int episode_steps = 50;                   //!< closed-loop steps of a sequential episode
  double learning_rate = 3e-4;              //!< AdamW default for `miso train`
  double loss_ctrl = 1.0, loss_state = 0.01, loss_pd = 0.01;  //!< MISO loss weights (pd only for pd/mix)
  double loss_pd_mix = -1;                  //!< pd weight of the mix loss; < 0: loss_pd
  double loss_pd_scale = 0.1;               //!< tanh soft-clip scale of the pairwise-distance loss
  ReferenceFormat reference_format = ReferenceFormat::Goal;
  //! Warm start for the next step: false keeps the shifted states; true re-simulates the shifted
  //! controls from the current state (for tasks whose step rewrites its inputs, e.g. driving).
  bool resimulate_warm_start = false;
  //! Wrap the angle components (Task::is_angle) of the reference and warm-start states before the
  //! network sees them (the cart-pole reference does this).
  bool wrap_angle_features = false;
  //! The §10 toy network: width 1, one head, tanh outputs, all-zero input. Only the toy sets it.
  bool toy_network = false;
  //! Default Λ of evaluation and rollouts: 0 = argmin J; > 0 = argmin J + beta * violation
  //! (Selection::CostPlusViolation; the task's constraint_violation counts, kernels/tasks/violation.hpp).
  double violation_beta = 0;
};

template <class S>
using TaskSolveFn = SolveResult<S> (*)(const ProblemBatch<S>&, const S* /*(B,K,H,NU)*/, int K, const SolverOptions&, Mode,
                                       const Selection<S>&);
template <class S>
using TaskRolloutFn = void (*)(const ProblemBatch<S>&, const S* /*(B,K,H,NU)*/, int K, S* /*states (B,K,H+1,NX)*/,
                               S* /*costs (B,K)*/);
template <class S>
using TaskWarmStartFn = void (*)(const S* prev_u /*(H,NU)*/, const S* prev_x /*(H+1,NX)*/, const S* x0 /*(NX)*/,
                                 S* ws_u /*(H,NU)*/, S* ws_x /*(H+1,NX)*/);
template <class S>
using TaskLossFn = nn::LossTerms (*)(nn::LossKind, const nn::LossWeights&, const S* u, const S* u_star, const S* x_star,
                                     int B, int K, S* du);

//! The violation CostPlusViolation adds for one candidate (kernels/tasks/violation.hpp).
template <class S>
using TaskViolationFn = double (*)(const S* u /*(H,NU)*/, const S* x /*(H+1,NX)*/, const S* ref /*(H+1,NX)*/);

//! Draws one problem from a seed: x0 (NX) and reference ((H+1), NX), reproducibly.
using ProblemSampler = std::function<void(std::uint64_t seed, double* x0, double* reference)>;
//! Makes the closed-loop plant of an episode from its seed.
using PlantFactory = std::function<std::unique_ptr<Environment>(std::uint64_t seed)>;

//! Everything miso needs of a task at run time. make_task_entry<Task>() fills it from a task type.
struct TaskEntry {
  std::string name;
  TaskShape shape;
  TaskTraits traits;
  std::vector<bool> is_angle;  //!< (NX) Task::is_angle
  ProblemSampler sample_problem;
  PlantFactory make_plant;
  //! Other closed-loop plants by name (`miso rollout|eval --plant NAME`), e.g. the reacher's "mujoco"
  //! where miso is built with MuJoCo; "model" always names make_plant.
  std::map<std::string, PlantFactory> plants;
  TaskSolveFn<float> solve_f = nullptr;  //!< the CPU solve (miso/solvers/solve_task.hpp)
  TaskSolveFn<double> solve_d = nullptr;
  TaskRolloutFn<float> rollout_f = nullptr;
  TaskRolloutFn<double> rollout_d = nullptr;
  TaskWarmStartFn<float> warm_start_f = nullptr;
  TaskWarmStartFn<double> warm_start_d = nullptr;
  TaskViolationFn<float> violation_f = nullptr;
  TaskViolationFn<double> violation_d = nullptr;
  TaskLossFn<float> loss_f = nullptr;  //!< the MISO training loss (miso/nn/losses_task.hpp)
  TaskLossFn<double> loss_d = nullptr;
  TaskSolveFn<float> cuda_solve_f = nullptr;  //!< set by the CUDA backend for tasks it was built for
  TaskSolveFn<double> cuda_solve_d = nullptr;

  template <class S> TaskSolveFn<S> solve() const;
  template <class S> TaskRolloutFn<S> rollout() const;
  template <class S> TaskWarmStartFn<S> warm_start() const;
  template <class S> TaskViolationFn<S> violation() const;
  template <class S> TaskLossFn<S> loss() const;
  template <class S> TaskSolveFn<S> cuda_solve() const;
};

/**
 * @brief Adds a task. Throws miso::Error if the name is empty, has characters other than
 * [a-z0-9_-], is already registered, or a required function (sampler, solve, rollout, warm start,
 * loss) is missing. Thread-safe; entries are never removed, so references stay valid.
 */
void register_task(TaskEntry entry);

//! The task called `name`; throws miso::Error listing the registered names otherwise.
const TaskEntry& find_task(const std::string& name);
bool has_task(const std::string& name);
std::vector<std::string> registered_task_names();  //!< in registration order (built-ins first)
std::string registered_task_list();                //!< "toy, cartpole, reacher, driving, ..." for messages

//! Sizes of a registered task (throws for unknown names).
inline TaskShape task_shape(const std::string& name) { return find_task(name).shape; }

//! The CUDA backend's hook (host/ never includes cuda/): installs the GPU solve of an already registered task.
void set_cuda_solve(const std::string& name, TaskSolveFn<float> f, TaskSolveFn<double> d);

template <> inline TaskSolveFn<float> TaskEntry::solve<float>() const { return solve_f; }
template <> inline TaskSolveFn<double> TaskEntry::solve<double>() const { return solve_d; }
template <> inline TaskRolloutFn<float> TaskEntry::rollout<float>() const { return rollout_f; }
template <> inline TaskRolloutFn<double> TaskEntry::rollout<double>() const { return rollout_d; }
template <> inline TaskWarmStartFn<float> TaskEntry::warm_start<float>() const { return warm_start_f; }
template <> inline TaskWarmStartFn<double> TaskEntry::warm_start<double>() const { return warm_start_d; }
template <> inline TaskViolationFn<float> TaskEntry::violation<float>() const { return violation_f; }
template <> inline TaskViolationFn<double> TaskEntry::violation<double>() const { return violation_d; }
template <> inline TaskLossFn<float> TaskEntry::loss<float>() const { return loss_f; }
template <> inline TaskLossFn<double> TaskEntry::loss<double>() const { return loss_d; }
template <> inline TaskSolveFn<float> TaskEntry::cuda_solve<float>() const { return cuda_solve_f; }
template <> inline TaskSolveFn<double> TaskEntry::cuda_solve<double>() const { return cuda_solve_d; }

}  // namespace miso
