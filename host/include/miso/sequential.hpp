// Sequential (closed-loop) evaluation, spec/reference.md §9 and spec/port.md "Metrics": at each
// step the problem psi is observed, the initializer proposes candidates from psi and the warm start,
// the optimizer solves (one Planner::plan, miso/planner.hpp), the first control is executed on the task's plant, and the next warm start
// is the solution shifted by one step. Per-step cost = J of the returned solution.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "miso/options.hpp"
#include "miso/planner.hpp"
#include "miso/solve.hpp"

namespace miso {

//! Episode length per task: cart-pole 50, reacher 250, driving 150, toy 5.
int default_episode_steps(const std::string& task);

//! One step of an episode as the closed loop sees it: the plant's state and reference and the warm
//! start (the previous solution shifted one step), in the plant's double precision; the planner
//! gets them as float32 (the solve API's type), one conversion per step at the plant boundary.
struct StepInput {
  const double* x0;          //!< (NX)
  const double* reference;   //!< (H+1, NX)
  const double* ws_controls; //!< (H, NU)
  const double* ws_states;   //!< (H+1, NX)
  int episode = 0, step = 0;
};

struct SequentialOptions {
  std::string task = "cartpole";
  int episodes = 100;
  std::uint64_t first_seed = 0;         //!< episode e uses seed first_seed + e
  int steps = 0;                        //!< 0: default_episode_steps(task)
  std::string plant;                    //!< the closed loop's plant: empty or "model" (the task's), or another of its plants ("mujoco")
  //! What plans each step (miso/planner.hpp): initializer, K, models, budgets, mode, Λ, backend. Its
  //! task is this task (leave it empty or equal). The default: the warm start alone, box-DDP's online budget.
  PlannerOptions planner;
  //! Called with each step's problem and its solve result (data generation, evaluation); may be empty.
  //! Called from several threads at once (one per episode in flight).
  std::function<void(const StepInput&, const SolveResult<float>&)> on_step;
  bool progress = false;                //!< print a progress line to stderr
};

struct EpisodeLog {
  std::uint64_t seed = 0;
  std::vector<double> step_costs;       //!< J of each step's returned solution
  std::vector<int> selected;            //!< candidate chosen at each step
  double mean = 0;
};

struct SequentialSummary {
  std::vector<EpisodeLog> episodes;
  double mean = 0, se = 0;              //!< over episodes of the per-episode mean
  int n = 0;
};

//! Runs the episodes with a planner made from options.planner (its model loaded once).
SequentialSummary run_sequential(const SequentialOptions& options);
//! The same with a planner already made (for options.task; options.planner is not read).
SequentialSummary run_sequential(const SequentialOptions& options, const Planner& planner);

//! The RNG stream id (MPPI noise) of step `step` of the episode with seed `seed`: distinct per step,
//! so consecutive steps do not reuse one noise draw.
std::uint32_t step_stream_id(std::uint64_t seed, int step);

//! Mean and standard error (sample std / sqrt(n); 0 for n = 1).
void mean_and_se(const std::vector<double>& v, double* mean, double* se);

}  // namespace miso
