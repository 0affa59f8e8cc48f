// The optimizer table (names, --help lines, budgets, validation, backends), option names and the
// paper's budget presets (spec/port.md "Budgets"). Adding an optimizer adds one row here.
#include "miso/options.hpp"

#include <cmath>
#include <cstdint>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

namespace {

//! samples · horizon · nu noise positions must fit the 32-bit Philox counter word
//! (kernels/solvers/noise.hpp); horizon <= 0: not checked (the solver checks it with its task).
void check_noise_counter(const char* opt, int samples, int nu, int horizon) {
  if (horizon <= 0) return;
  MISO_CHECK(static_cast<std::uint64_t>(samples) * static_cast<std::uint64_t>(horizon) * static_cast<std::uint64_t>(nu) <=
                 0xFFFFFFFFull,
             opt, " samples too large for the noise counter (", samples, ")");
}

void check_per_control(const char* what, const std::vector<double>& v, int n, const char* dim) {
  MISO_CHECK(v.empty() || static_cast<int>(v.size()) == n, what, " needs one value per ", dim, " dimension (", n, "), got ",
             v.size());
  for (double s : v) MISO_CHECK(std::isfinite(s) && s >= 0, what, " entries must be finite and >= 0");
}

const std::vector<OptimizerInfo>& table() {
  static const std::vector<OptimizerInfo> t = {
      {Optimizer::BoxDdp, "box-ddp", "first-order box-DDP (mpc.pytorch, the paper's cart-pole optimizer)",
       [](SolverOptions& s) { s.boxddp.iterations = 2; s.boxddp.max_linesearch_iter = 1; },
       [](SolverOptions& s) { s.boxddp.iterations = 10; s.boxddp.max_linesearch_iter = 3; },
       [](const SolverOptions& s, int, int, int) { validate(s.boxddp); }, true, true, true},
      {Optimizer::Mppi, "mppi", "MPPI, path-integral weighting of Philox samples (pytorch_mppi, the paper's reacher optimizer)",
       [](SolverOptions& s) { s.mppi.updates = 1; s.mppi.samples = 3; },
       [](SolverOptions& s) { s.mppi.updates = 1; s.mppi.samples = 50; },
       [](const SolverOptions& s, int, int nu, int h) { validate(s.mppi, nu, h); }, true, true, true},
      {Optimizer::Ilqr, "ilqr", "iLQR with a trust region (nuPlan's tracker, the paper's driving optimizer)",
       [](SolverOptions& s) { s.ilqr.iterations = 2; },
       [](SolverOptions& s) { s.ilqr.iterations = 20; },
       [](const SolverOptions& s, int nx, int nu, int) { validate(s.ilqr, nx, nu); }, true, true, true},
      {Optimizer::Cem, "cem", "cross-entropy method: elite refits of a Gaussian over control sequences (mbrl-lib / pytorch-cem)",
       [](SolverOptions& s) { s.cem.iterations = 2; s.cem.samples = 8; },
       [](SolverOptions& s) { s.cem.iterations = 5; s.cem.samples = 50; },
       [](const SolverOptions& s, int, int nu, int h) { validate(s.cem, nu, h); }, true, true, true},
  };
  return t;
}

}  // namespace

const std::vector<OptimizerInfo>& optimizer_table() { return table(); }

const OptimizerInfo& optimizer_info(Optimizer o) {
  for (const auto& r : table())
    if (r.id == o) return r;
  throw Error("optimizer #" + std::to_string(static_cast<int>(o)) + " is not in the optimizer table (" + optimizer_names() + ")");
}

std::string optimizer_names(const std::string& sep) {
  std::string s;
  for (const auto& r : table()) s += (s.empty() ? "" : sep) + r.name;
  return s;
}

Optimizer parse_optimizer(const std::string& name) {
  for (const auto& r : table())
    if (name == r.name) return r.id;
  throw Error("unknown optimizer '" + name + "' (expected one of " + optimizer_names() + ")");
}

std::string optimizer_name(Optimizer o) {
  for (const auto& r : table())
    if (r.id == o) return r.name;
  return "optimizer #" + std::to_string(static_cast<int>(o));
}

Mode parse_mode(const std::string& name) {
  if (name == "single") return Mode::Single;
  if (name == "multiple") return Mode::Multiple;
  throw Error("unknown mode '" + name + "' (expected single or multiple)");
}

std::string mode_name(Mode m) { return m == Mode::Single ? "single" : "multiple"; }

Optimizer default_optimizer(const std::string& task) { return find_task(task).traits.optimizer; }

// Every row's budget is set, whichever optimizer is chosen, so a preset carries the budgets of all.
SolverOptions online_preset(const std::string&, Optimizer o) {
  optimizer_info(o);  // throws for a value outside the table
  SolverOptions s;
  s.optimizer = o;
  for (const auto& r : table()) r.online(s);
  return s;
}

SolverOptions oracle_preset(const std::string&, Optimizer o) {
  optimizer_info(o);
  SolverOptions s;
  s.optimizer = o;
  for (const auto& r : table()) r.oracle(s);
  return s;
}

void validate(const BoxDdpOptions& b) {
  MISO_CHECK(b.iterations >= 1, "box-ddp iterations must be >= 1 (got ", b.iterations, ")");
  MISO_CHECK(b.max_linesearch_iter >= 1, "box-ddp linesearch must be >= 1 (got ", b.max_linesearch_iter, ")");
  MISO_CHECK(b.linesearch_decay > 0 && b.linesearch_decay < 1, "box-ddp linesearch_decay must be in (0, 1)");
  MISO_CHECK(b.pnqp_iter >= 1, "box-ddp pnqp_iter must be >= 1");
  MISO_CHECK(b.not_improved_lim >= 0, "box-ddp not_improved_lim must be >= 0");
}

void validate(const MppiOptions& m, int nu, int horizon) {
  MISO_CHECK(m.updates >= 1, "mppi updates must be >= 1 (got ", m.updates, ")");
  MISO_CHECK(m.samples >= 1, "mppi samples must be >= 1 (got ", m.samples, ")");
  check_noise_counter("mppi", m.samples, nu, horizon);
  MISO_CHECK(std::isfinite(m.lambda) && m.lambda > 0, "mppi lambda must be a positive finite number (got ", m.lambda, ")");
  check_per_control("mppi noise_sigma", m.noise_sigma, nu, "control");
}

void validate(const IlqrOptions& il, int nx, int nu) {
  MISO_CHECK(il.iterations >= 1, "ilqr iterations must be >= 1 (got ", il.iterations, ")");
  check_per_control("ilqr state_trust_region", il.state_trust_region, nx, "state");
  check_per_control("ilqr input_trust_region", il.input_trust_region, nu, "control");
}

void validate(const CemOptions& c, int nu, int horizon) {
  MISO_CHECK(c.iterations >= 1, "cem iterations must be >= 1 (got ", c.iterations, ")");
  MISO_CHECK(c.samples >= 1, "cem samples must be >= 1 (got ", c.samples, ")");
  check_noise_counter("cem", c.samples, nu, horizon);
  MISO_CHECK(std::isfinite(c.elite_fraction) && c.elite_fraction > 0 && c.elite_fraction <= 1,
             "cem elite_fraction must be in (0, 1] (got ", c.elite_fraction, ")");
  MISO_CHECK(std::isfinite(c.momentum) && c.momentum >= 0 && c.momentum <= 1, "cem momentum must be in [0, 1] (got ",
             c.momentum, ")");
  check_per_control("cem init_std", c.init_std, nu, "control");
}

void validate(const SolverOptions& o, int nx, int nu, int horizon) {
  for (const auto& r : table()) r.validate(o, nx, nu, horizon);
  MISO_CHECK(std::isfinite(o.wall_ms) && o.wall_ms >= 0, "wall-clock budget must be >= 0 ms (got ", o.wall_ms, ")");
}

}  // namespace miso
