// add_solver_flags / make_solver_options (solver_cli.hpp). The optimizers and their --help lines come
// from the optimizer table (miso/options.hpp); the validity of a value is miso::validate's.
#include "solver_cli.hpp"

#include <cmath>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::tools {

namespace {

std::string optimizer_help() {
  std::string s = "one of " + optimizer_names(" | ") +
                  " (default: the task's, TaskTraits::optimizer: cartpole/toy box-ddp, reacher mppi, driving ilqr)";
  for (const auto& r : optimizer_table()) s += std::string("; ") + r.name + ": " + r.description;
  return s;
}

//! Applies one flag's value, then validates the options: an invalid value is reported with the flag's
//! name in front of the field's message.
template <class Set>
void apply_flag(const char* flag, SolverOptions& o, const TaskShape& sh, Set set) {
  set(o);
  try {
    validate(o, sh.nx, sh.nu, sh.horizon);
  } catch (const Error& e) {
    throw Error(std::string(flag) + ": " + e.what());
  }
}

}  // namespace

void add_solver_flags(CLI::App& app, SolverFlags& f, const std::string& seed_flag) {
  app.add_option("--optimizer", f.optimizer, optimizer_help());
  app.add_option("--preset", f.preset, "online | oracle budget preset the other flags start from")->capture_default_str();
  app.add_option("--iters", f.iters,
                 "iterations: box-DDP lqr_iter, iLQR iterations, MPPI updates, CEM iterations (online: 2, 2, 1, 2)");
  app.add_option("--linesearch", f.linesearch, "box-DDP max_linesearch_iter (online 1, oracle 3)");
  app.add_option("--samples", f.samples, "MPPI samples per update (online 3, oracle 50) and CEM samples per iteration (8, 50)");
  app.add_option("--noise-sigma", f.noise_sigma, "MPPI noise std per control dimension, comma separated (default sqrt(1e-3) each)")->delimiter(',');
  app.add_option("--lambda", f.lambda, "MPPI temperature (default 1e-4)");
  app.add_option("--elite-fraction", f.elite_fraction, "CEM elite fraction in (0, 1]: elites = max(1, ceil(fraction * samples)) (default 0.1)");
  app.add_option("--momentum", f.momentum, "CEM momentum in [0, 1] on the mean and std (default 0.1)");
  app.add_option("--init-std", f.init_std, "CEM initial std per control dimension, comma separated (default sqrt(1e-3) each)")->delimiter(',');
  app.add_option("--budget-ms", f.budget_ms, "wall-clock budget per optimizer run in ms, checked after each iteration (0: none)");
  app.add_option(seed_flag, f.seed, "MPPI / CEM noise seed (Philox key)")->capture_default_str();
}

SolverOptions make_solver_options(const SolverFlags& f, const std::string& task) {
  const TaskShape sh = task_shape(task);
  const Optimizer opt = f.optimizer.empty() ? default_optimizer(task) : parse_optimizer(f.optimizer);
  SolverOptions o;
  if (f.preset == "online") o = online_preset(task, opt);
  else if (f.preset == "oracle") o = oracle_preset(task, opt);
  else throw Error("unknown --preset '" + f.preset + "' (expected online or oracle)");
  if (f.iters)
    apply_flag("--iters", o, sh, [&](SolverOptions& s) {
      s.boxddp.iterations = s.ilqr.iterations = s.mppi.updates = s.cem.iterations = *f.iters;
    });
  if (f.linesearch) apply_flag("--linesearch", o, sh, [&](SolverOptions& s) { s.boxddp.max_linesearch_iter = *f.linesearch; });
  if (f.samples) apply_flag("--samples", o, sh, [&](SolverOptions& s) { s.mppi.samples = s.cem.samples = *f.samples; });
  if (!f.noise_sigma.empty()) apply_flag("--noise-sigma", o, sh, [&](SolverOptions& s) { s.mppi.noise_sigma = f.noise_sigma; });
  if (f.lambda) apply_flag("--lambda", o, sh, [&](SolverOptions& s) { s.mppi.lambda = *f.lambda; });
  if (f.elite_fraction) apply_flag("--elite-fraction", o, sh, [&](SolverOptions& s) { s.cem.elite_fraction = *f.elite_fraction; });
  if (f.momentum) apply_flag("--momentum", o, sh, [&](SolverOptions& s) { s.cem.momentum = *f.momentum; });
  if (!f.init_std.empty()) apply_flag("--init-std", o, sh, [&](SolverOptions& s) { s.cem.init_std = f.init_std; });
  apply_flag("--budget-ms", o, sh, [&](SolverOptions& s) { s.wall_ms = f.budget_ms; });
  o.mppi.seed = o.cem.seed = f.seed;
  validate(o, sh.nx, sh.nu, sh.horizon);
  return o;
}

}  // namespace miso::tools
