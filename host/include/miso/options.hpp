// Optimizer options and the optimizer table. Defaults are the paper's online settings
// (spec/reference.md §7, spec/port.md "Budgets"); miso::online_preset / oracle_preset give the named
// presets per task. The table (optimizer_table(), host/core/options.cpp) is the one list of
// optimizers: names, --help lines, budgets, validation and which backends implement each; the CLI,
// datagen, the CPU dispatch (miso/solvers/solve_task.hpp) and the CUDA dispatch read it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace miso {

enum class Optimizer { BoxDdp, Mppi, Ilqr, Cem };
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

//! Cross-entropy method (the standard CEM for MPC, as mbrl-lib's CEMOptimizer and pytorch-cem; the
//! algorithm is documented in miso/solvers/cem.hpp). Not one of the paper's optimizers.
struct CemOptions {
  int iterations = 2;               //!< sampling rounds per solve
  int samples = 8;                  //!< sequences drawn per iteration
  double elite_fraction = 0.1;      //!< elites = max(1, ceil(elite_fraction * samples)); in (0, 1]
  double momentum = 0.1;            //!< mean <- m * mean + (1 - m) * elite mean (same for std); in [0, 1]
  std::vector<double> init_std;     //!< per-control initial std; empty: MPPI's default sigma (sqrt(1e-3))
  std::uint64_t seed = 0;           //!< Philox key; the counter also holds problem id, candidate, iteration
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
  CemOptions cem;
  double wall_ms = 0;
};

//! One row of the optimizer table: all that the CLI, the options, datagen and the backends' dispatch
//! know about an optimizer besides its algorithm.
struct OptimizerInfo {
  Optimizer id;
  const char* name;          //!< CLI and file name ("box-ddp")
  const char* description;   //!< one line for --help
  void (*online)(SolverOptions&);  //!< sets this optimizer's online budget
  void (*oracle)(SolverOptions&);  //!< sets its oracle budget
  //! Throws miso::Error naming the first invalid field of this optimizer's options (horizon <= 0:
  //! the horizon-dependent checks are skipped).
  void (*validate)(const SolverOptions&, int nx, int nu, int horizon);
  bool cpu;                  //!< implemented by the CPU backend (miso/solvers/solve_task.hpp)
  bool cuda_thread;          //!< implemented by the CUDA backend as cuda::SolverImpl::thread_per_candidate
  bool cuda_warp;            //!< ... and as cuda::SolverImpl::warp_per_candidate
};

//! Every optimizer, in enum order.
const std::vector<OptimizerInfo>& optimizer_table();
//! The row of o; throws miso::Error for a value that has none.
const OptimizerInfo& optimizer_info(Optimizer o);
//! The table's names joined by sep ("box-ddp, mppi, ilqr, cem").
std::string optimizer_names(const std::string& sep = ", ");

Optimizer parse_optimizer(const std::string& name);  //!< a name of the table; throws listing them otherwise
std::string optimizer_name(Optimizer o);             //!< the table's name ("optimizer #n" outside it)
Mode parse_mode(const std::string& name);            //!< "single" | "multiple"
std::string mode_name(Mode m);

//! The task's default optimizer, TaskTraits::optimizer (the paper's: cartpole and toy box-DDP, reacher MPPI,
//! driving iLQR).
Optimizer default_optimizer(const std::string& task);
//! The online (data-generation / deployment) budget of optimizer o, for the given task.
SolverOptions online_preset(const std::string& task, Optimizer o);
//! The oracle budget (box-DDP 10 iterations x 3 trials, MPPI 50 samples, iLQR 20 iterations, CEM 5 x 50).
SolverOptions oracle_preset(const std::string& task, Optimizer o);
//! Throws miso::Error naming the first invalid field of any optimizer's options and of wall_ms
//! (nx, nu, horizon: the task's state size, control size and horizon; horizon <= 0 skips the checks
//! that need it, the sample counts against the 32-bit noise counter).
void validate(const SolverOptions& o, int nx, int nu, int horizon = 0);
//! Per-optimizer validation, as the solvers call it on the options they are given (the table's
//! validate functions call these).
void validate(const BoxDdpOptions& o);
void validate(const MppiOptions& o, int nu, int horizon);
void validate(const IlqrOptions& o, int nx, int nu);
void validate(const CemOptions& o, int nu, int horizon);

}  // namespace miso
