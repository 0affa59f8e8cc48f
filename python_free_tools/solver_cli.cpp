// add_solver_flags / make_solver_options (solver_cli.hpp).
#include "solver_cli.hpp"

#include <cmath>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::tools {

void add_solver_flags(CLI::App& app, SolverFlags& f, const std::string& seed_flag) {
  app.add_option("--optimizer", f.optimizer, "box-ddp | mppi | ilqr (default: the task's, TaskTraits::optimizer: cartpole/toy box-ddp, reacher mppi, driving ilqr)");
  app.add_option("--preset", f.preset, "online | oracle budget preset the other flags start from")->capture_default_str();
  app.add_option("--iters", f.iters, "iterations: box-DDP lqr_iter, iLQR iterations, MPPI updates (online: 2, 2, 1)");
  app.add_option("--linesearch", f.linesearch, "box-DDP max_linesearch_iter (online 1, oracle 3)");
  app.add_option("--samples", f.samples, "MPPI samples per update (online 3, oracle 50)");
  app.add_option("--noise-sigma", f.noise_sigma, "MPPI noise std per control dimension, comma separated (default sqrt(1e-3) each)")->delimiter(',');
  app.add_option("--lambda", f.lambda, "MPPI temperature (default 1e-4)");
  app.add_option("--budget-ms", f.budget_ms, "wall-clock budget per optimizer run in ms, checked after each iteration (0: none)");
  app.add_option(seed_flag, f.seed, "MPPI noise seed (Philox key)")->capture_default_str();
}

SolverOptions make_solver_options(const SolverFlags& f, const std::string& task) {
  const TaskShape sh = task_shape(task);
  const Optimizer opt = f.optimizer.empty() ? default_optimizer(task) : parse_optimizer(f.optimizer);
  SolverOptions o;
  if (f.preset == "online") o = online_preset(task, opt);
  else if (f.preset == "oracle") o = oracle_preset(task, opt);
  else throw Error("unknown --preset '" + f.preset + "' (expected online or oracle)");
  if (f.iters) {
    MISO_CHECK(*f.iters >= 1, "--iters must be >= 1 (got ", *f.iters, ")");
    o.boxddp.iterations = o.ilqr.iterations = o.mppi.updates = *f.iters;
  }
  if (f.linesearch) {
    MISO_CHECK(*f.linesearch >= 1, "--linesearch must be >= 1 (got ", *f.linesearch, ")");
    o.boxddp.max_linesearch_iter = *f.linesearch;
  }
  if (f.samples) {
    MISO_CHECK(*f.samples >= 1, "--samples must be >= 1 (got ", *f.samples, ")");
    o.mppi.samples = *f.samples;
  }
  if (!f.noise_sigma.empty()) {
    MISO_CHECK(static_cast<int>(f.noise_sigma.size()) == sh.nu, "--noise-sigma needs one value per control dimension (", sh.nu,
               " for ", task, "), got ", f.noise_sigma.size());
    for (double s : f.noise_sigma) MISO_CHECK(std::isfinite(s) && s >= 0, "--noise-sigma values must be finite and >= 0 (got ", s, ")");
    o.mppi.noise_sigma = f.noise_sigma;
  }
  if (f.lambda) {
    MISO_CHECK(std::isfinite(*f.lambda) && *f.lambda > 0, "--lambda must be a positive number (got ", *f.lambda, ")");
    o.mppi.lambda = *f.lambda;
  }
  MISO_CHECK(std::isfinite(f.budget_ms) && f.budget_ms >= 0, "--budget-ms must be >= 0 (got ", f.budget_ms, ")");
  o.mppi.seed = f.seed;
  o.wall_ms = f.budget_ms;
  validate(o, sh.nx, sh.nu);
  return o;
}

}  // namespace miso::tools
