// Optimizer options. Defaults are the paper's online settings (spec/reference.md §7, spec/port.md
// "Budgets"); miso::online_preset / oracle_preset give the named presets per task.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace miso {

enum class Optimizer { BoxDdp, Mppi, Ilqr };
enum class Mode { Single, Multiple };

//! First-order box-DDP (mpc.pytorch as vendored by the paper, §7.1).
struct BoxDdpOptions {
  int iterations = 2;               //!< lqr_iter
  int max_linesearch_iter = 1;      //!< forward-pass trials (1 = no backtracking)
  double linesearch_decay = 0.5;    //!< step factor for the elements whose cost went up
  double eps = 1e-7;                //!< stop when the full control step norm falls under this
  int not_improved_lim = 3;         //!< stop after this many iterations without a new best
  double best_cost_eps = 1e-5;      //!< a new iterate is "best" if J' <= J_best + this
  int pnqp_iter = 1;                //!< projected-Newton iterations of the box QP
};

//! MPPI (pytorch_mppi as vendored by the paper, §7.2).
struct MppiOptions {
  int updates = 1;                  //!< MPPI updates (command() calls) per solve
  int samples = 3;                  //!< perturbed rollouts per update
  std::vector<double> noise_sigma;  //!< per-control noise std; empty: the task's default (sqrt(1e-3))
  double lambda = 1e-4;             //!< temperature
  std::uint64_t seed = 0;           //!< Philox key; the counter also holds problem id, candidate, update
};

//! iLQR with trust region (nuPlan's ILQRSolver in MISO's run_ilqr loop, §7.3).
struct IlqrOptions {
  int iterations = 2;                       //!< full iterations (no convergence early exit)
  std::vector<double> state_trust_region;   //!< diagonal, one per state; empty: all 1
  std::vector<double> input_trust_region;   //!< diagonal, one per control; empty: all 1
};

//! Everything one optimizer call needs. wall_ms > 0 adds a wall-clock budget: the clock is read
//! after each full iteration, at least one iteration always runs, and the iteration count is a cap.
struct SolverOptions {
  Optimizer optimizer = Optimizer::BoxDdp;
  BoxDdpOptions boxddp;
  MppiOptions mppi;
  IlqrOptions ilqr;
  double wall_ms = 0;
};

Optimizer parse_optimizer(const std::string& name);  //!< "box-ddp" | "mppi" | "ilqr"; throws otherwise
std::string optimizer_name(Optimizer o);
Mode parse_mode(const std::string& name);            //!< "single" | "multiple"
std::string mode_name(Mode m);

//! The task's default optimizer, TaskTraits::optimizer (the paper's: cartpole and toy box-DDP, reacher MPPI,
//! driving iLQR).
Optimizer default_optimizer(const std::string& task);
//! The online (data-generation / deployment) budget of optimizer o, for the given task.
SolverOptions online_preset(const std::string& task, Optimizer o);
//! The oracle budget (box-DDP 10 iterations x 3 trials, MPPI 50 samples, iLQR 20 iterations).
SolverOptions oracle_preset(const std::string& task, Optimizer o);
//! Throws miso::Error naming the first invalid field (nx, nu: the task's state and control sizes).
void validate(const SolverOptions& o, int nx, int nu);

}  // namespace miso
