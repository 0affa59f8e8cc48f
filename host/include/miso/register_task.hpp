// Turning a task type into a registry entry (miso/task_registry.hpp). Include this header in the one
// source file that registers your task: it instantiates the CPU solvers, rollouts, warm start and
// the training loss for it. The task type must satisfy the concept of kernels/tasks/task_concept.hpp;
// the guide python_free_tools/examples/WRITING_A_TASK.md walks through an example.
//
//   miso::TaskTraits traits;                     // defaults: box-DDP, 50-step episodes, ...
//   traits.optimizer = miso::Optimizer::Ilqr;
//   miso::register_task<MyTask>(traits, &my_sampler);  // now "my_task" works everywhere
#pragma once

#include <algorithm>
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "miso/solvers/solve_task.hpp"
#include "miso/nn/losses_task.hpp"
#include "miso/solvers/common.hpp"
#include "kernels/tasks/violation.hpp"
#include "miso/environment.hpp"
#include "miso/parallel.hpp"
#include "miso/task_registry.hpp"

namespace miso {

//! The plant of a task without its own: the model itself, in float32 (the paper's cart-pole and
//! reacher plants), starting from a problem drawn by the task's sampler from the episode seed.
template <class Task>
class ModelEnvironment final : public Environment {
 public:
  ModelEnvironment(const ProblemSampler& sample, std::uint64_t seed) : ref_((Task::H + 1) * Task::NX) {
    sample(seed, x_, ref_.data());
  }
  void observe(double* x0, double* reference) const override {
    std::copy(x_, x_ + Task::NX, x0);
    std::copy(ref_.begin(), ref_.end(), reference);
  }
  //! The next state is step(x0, u_0) in float32, which is the solution's states[1] whenever the
  //! solution was rolled out from x0.
  void step(const double* controls, const double*) override {
    float x[Task::NX], u[Task::NU], xn[Task::NX];
    for (int i = 0; i < Task::NX; ++i) x[i] = float(x_[i]);
    for (int j = 0; j < Task::NU; ++j) u[j] = float(controls[j]);
    Task::template step<float>(p_, x, u, xn, nullptr);
    for (int i = 0; i < Task::NX; ++i) x_[i] = xn[i];
  }

 private:
  typename Task::Params p_{};
  double x_[Task::NX];
  std::vector<double> ref_;
};

namespace detail {

template <class Task, class S>
SolveResult<S> task_solve(const ProblemBatch<S>& pb, const S* candidates, int K, const SolverOptions& o, Mode mode,
                          const Selection<S>& sel) {
  return host::solve_task<Task, S>(typename Task::Params{}, pb, candidates, K, o, mode, sel);
}

template <class Task, class S>
void task_rollout(const ProblemBatch<S>& pb, const S* candidates, int K, S* states, S* costs) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const typename Task::Params p{};
  parallel_for(static_cast<int64_t>(pb.B) * K, [&](int64_t i) {
    const int64_t b = i / K;
    S ua[H * NU];
    costs[i] = host::rollout<Task, S>(p, pb.x0.data() + b * NX, pb.reference.data() + b * (H + 1) * NX,
                                      candidates + i * H * NU, ua, states + i * (H + 1) * NX);
  });
}

// The previous solution shifted one step, zero-padded; Resimulate rolls the shifted controls out
// from x0 (controls as the step applies them), otherwise the shifted states are kept, zero-padded.
template <class Task, class S, bool Resimulate>
void task_warm_start(const S* prev_u, const S* prev_x, const S* x0, S* ws_u, S* ws_x) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  std::copy(prev_u + NU, prev_u + H * NU, ws_u);
  std::fill(ws_u + (H - 1) * NU, ws_u + H * NU, S(0));
  if constexpr (Resimulate) {
    const typename Task::Params p{};
    std::vector<S> ref((H + 1) * NX, S(0));  // the cost is not needed, only the states
    host::rollout<Task, S>(p, x0, ref.data(), ws_u, ws_u, ws_x);
  } else {
    (void)x0;
    std::copy(prev_x + NX, prev_x + (H + 1) * NX, ws_x);
    std::fill(ws_x + H * NX, ws_x + (H + 1) * NX, S(0));
  }
}

template <class Task, class S>
double task_violation(const S* u, const S* x, const S* ref) {
  return selection_violation<Task, S>(typename Task::Params{}, u, x, ref);
}

template <class Task, class S>
nn::LossTerms task_loss(nn::LossKind kind, const nn::LossWeights& w, const S* u, const S* u_star, const S* x_star, int B,
                        int K, S* du) {
  return nn::miso_loss_task<Task, S>(typename Task::Params{}, kind, w, u, u_star, x_star, B, K, du);
}

}  // namespace detail

/**
 * @brief The registry entry of Task: name Task::kName, sizes, the CPU functions instantiated for
 * float and double, the sampler, and the plant (the model when `plant` is empty).
 * @param sample draws x0 (NX) and the reference ((H+1), NX) of a problem from a seed.
 */
template <class Task>
TaskEntry make_task_entry(TaskTraits traits, ProblemSampler sample, PlantFactory plant = {}) {
  static_assert(Task::NX >= 1 && Task::NU >= 1 && Task::H >= 1, "task sizes must be positive");
  TaskEntry e;
  e.name = Task::kName;
  e.shape = TaskShape{Task::NX, Task::NU, Task::H};
  e.traits = std::move(traits);
  for (int i = 0; i < Task::NX; ++i) e.is_angle.push_back(Task::is_angle(i));
  e.sample_problem = std::move(sample);
  if (plant) {
    e.make_plant = std::move(plant);
  } else {
    ProblemSampler s = e.sample_problem;
    e.make_plant = [s](std::uint64_t seed) -> std::unique_ptr<Environment> {
      return std::make_unique<ModelEnvironment<Task>>(s, seed);
    };
  }
  e.solve_f = &detail::task_solve<Task, float>;
  e.solve_d = &detail::task_solve<Task, double>;
  e.rollout_f = &detail::task_rollout<Task, float>;
  e.rollout_d = &detail::task_rollout<Task, double>;
  e.warm_start_f = e.traits.resimulate_warm_start ? &detail::task_warm_start<Task, float, true>
                                                  : &detail::task_warm_start<Task, float, false>;
  e.warm_start_d = e.traits.resimulate_warm_start ? &detail::task_warm_start<Task, double, true>
                                                  : &detail::task_warm_start<Task, double, false>;
  e.violation_f = &detail::task_violation<Task, float>;
  e.violation_d = &detail::task_violation<Task, double>;
  e.loss_f = &detail::task_loss<Task, float>;
  e.loss_d = &detail::task_loss<Task, double>;
  return e;
}

//! register_task(make_task_entry<Task>(...)): afterwards every subcommand accepts `--task <kName>`.
template <class Task>
void register_task(TaskTraits traits, ProblemSampler sample, PlantFactory plant = {}) {
  register_task(make_task_entry<Task>(std::move(traits), std::move(sample), std::move(plant)));
}

}  // namespace miso
