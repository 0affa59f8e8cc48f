// The MISO step, the engine's centre: a batch of problems and their warm starts in; the
// initializer's candidates (miso/initializer.hpp: warm start, perturbations, regression, ensemble,
// multi-output, MISO pd/wta/mix, MISO* with the warm start as candidate 0, oracle), refined by the
// optimizer (single or multiple mode, miso/options.hpp) and chosen by Λ (miso/solve.hpp) out.
// `miso eval`, `rollout`, `datagen`, `demo`, the closed loop (miso/sequential.hpp) and the
// benchmarks all plan through this object, so the step is read once, here and in host/planner/planner.cpp.
//
//   miso::PlannerOptions o = miso::default_planner_options("driving");
//   o.initializer = "miso-wta-star";
//   o.models_dir = "python_free_tools/models";
//   miso::Planner planner(o);                                   // loads the model, checks everything
//   miso::SolveResult<float> r = planner.plan(problems, ws_u, ws_x);
//   const float* u = r.selected_controls(0);                    // execute u[0], shift, repeat
//
// Backends: Backend::Cpu runs the initializer and the solver on the host (Eigen/OpenMP). Backend::Cuda
// runs the solver, its rollouts and Λ on the GPU (cuda/solvers/solve.h); for an initializer that is a
// model's candidates (regression, multi-output, ensemble, MISO pd/wta/mix and MISO*) the whole step
// stays on the device (cuda/planner/device_step.cu: the features go up, the fused forward writes the
// candidates where the solver reads them, one CUDA graph per batch size), installed by
// miso::cuda::register_planner_step(); the perturbation baselines propose on the host.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "miso/initializer.hpp"
#include "miso/options.hpp"
#include "miso/solve.hpp"

namespace miso {

struct PlannerOptions {
  std::string task;
  std::string initializer = "warm-start";  //!< a registered initializer (miso/initializer.hpp)
  int K = 32;                              //!< the initializer's K (MISO* hands K + 1 candidates to the optimizer)
  std::string models_dir;                  //!< models are read from model_path(models_dir, task, file, K)
  double perturb_sigma = 0.01;             //!< the perturbation baselines' N(0, sigma^2)
  std::uint64_t seed = 0;                  //!< the perturbation baselines' noise seed
  SolverOptions online;                    //!< optimizer and budget of every initializer but the oracle
  SolverOptions oracle;                    //!< the budget of an initializer with oracle_budget (the oracle proxy)
  Mode mode = Mode::Single;                //!< single: Λ on the initial candidates, one solve; multiple: solve all, then Λ
  double violation_beta = -1;              //!< Λ: argmin J + beta * violation; < 0: the task's default
  Backend backend = Backend::Cpu;
  //! Backend::Cuda and a model initializer: the forward on the GPU too (the whole step on the device);
  //! false: the forward on the host, the solve on the GPU.
  bool device_forward = true;
};

//! What a backend's whole-step implementation is made from: a model initializer's model (its K
//! candidates), whether the warm start is candidate 0, the budget, mode and Λ.
struct DevicePlanSetup {
  std::string task;
  std::shared_ptr<const nn::Model> model;
  bool warm_start_slot = false;
  SolverOptions solver;
  Mode mode = Mode::Single;
  Selection<float> selection;
};
//! One step on the device for B problems and their warm starts (Planner::plan's contract).
using DevicePlanStep = std::function<SolveResult<float>(const ProblemBatch<float>&, const float* ws_controls, const float* ws_states)>;
//! The CUDA backend installs its factory here (host/ never includes CUDA); empty: none installed.
void set_cuda_plan_step(std::function<DevicePlanStep(const DevicePlanSetup&)> factory);
bool has_cuda_plan_step();

//! The paper's settings for a task: its optimizer at the online and oracle presets, the warm start.
PlannerOptions default_planner_options(const std::string& task);

class Planner {
 public:
  /**
   * @brief Checks the options (task, initializer, K, budgets, sigma, beta) and makes the initializer
   * (its model is loaded now, so a missing or mismatched file fails here, before any solve).
   * Throws miso::Error naming the problem.
   */
  explicit Planner(PlannerOptions options);

  /**
   * @brief One MISO step for B problems. ws_controls (B, H, NU) and ws_states (B, H+1, NX) are the
   * warm starts (the initializer's input, and candidate 0 where it adds the warm start).
   * Returns the solve result over the candidates_per_problem() candidates of each problem; the
   * guarantees of miso::solve hold (no NaN leaves, a diverging candidate is dropped). Inputs that are not finite
   * are refused (miso::Error) on both backends: problems and a warm start that is candidate 0 by name, and on the
   * device a network input by its position (the host path meets it as non-finite candidates). Thread-safe:
   * the closed loop calls it from one thread per episode.
   */
  SolveResult<float> plan(const ProblemBatch<float>& problems, const float* ws_controls, const float* ws_states) const;

  //! The initial candidates plan() hands to the optimizer, (B, candidates_per_problem(), H, NU).
  std::vector<float> candidates(const ProblemBatch<float>& problems, const float* ws_controls, const float* ws_states) const;

  int candidates_per_problem() const { return candidates_; }
  //! Whether the initializer proposes candidates of its own (false: the warm start alone).
  bool proposes() const { return static_cast<bool>(propose_); }
  const PlannerOptions& options() const { return o_; }
  const InitializerEntry& initializer() const { return *entry_; }
  const SolverOptions& solver() const { return entry_->oracle_budget ? o_.oracle : o_.online; }  //!< the budget plan() uses
  const Selection<float>& selection() const { return selection_; }
  //! Whether candidate 0 is the warm start (MISO*, the warm start alone, the oracle).
  bool warm_start_is_candidate_0() const { return entry_->with_warm_start; }
  //! Whether plan() runs the whole step on the device (Backend::Cuda, a model initializer, device_forward).
  bool step_on_device() const { return static_cast<bool>(device_); }

 private:
  //! Task, batch (miso::validate) and warm-start pointers: what plan() and candidates() need before proposing.
  void check_inputs(const ProblemBatch<float>& problems, const float* ws_controls, const float* ws_states) const;

  PlannerOptions o_;
  TaskShape shape_;
  const InitializerEntry* entry_ = nullptr;
  Proposer propose_;  // empty: the warm start alone
  DevicePlanStep device_;  // set: the whole step on the device
  Selection<float> selection_;
  int candidates_ = 0;
};

}  // namespace miso
