// Option names, validation and the paper's budget presets (spec/port.md "Budgets").
#include "miso/options.hpp"

#include <cmath>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

Optimizer parse_optimizer(const std::string& name) {
  if (name == "box-ddp") return Optimizer::BoxDdp;
  if (name == "mppi") return Optimizer::Mppi;
  if (name == "ilqr") return Optimizer::Ilqr;
  throw Error("unknown optimizer '" + name + "' (expected box-ddp, mppi or ilqr)");
}

std::string optimizer_name(Optimizer o) {
  switch (o) {
    case Optimizer::BoxDdp: return "box-ddp";
    case Optimizer::Mppi: return "mppi";
    case Optimizer::Ilqr: return "ilqr";
  }
  return "?";
}

Mode parse_mode(const std::string& name) {
  if (name == "single") return Mode::Single;
  if (name == "multiple") return Mode::Multiple;
  throw Error("unknown mode '" + name + "' (expected single or multiple)");
}

std::string mode_name(Mode m) { return m == Mode::Single ? "single" : "multiple"; }

Optimizer default_optimizer(const std::string& task) { return find_task(task).traits.optimizer; }

SolverOptions online_preset(const std::string&, Optimizer o) {
  SolverOptions s;
  s.optimizer = o;
  s.boxddp.iterations = 2;
  s.boxddp.max_linesearch_iter = 1;
  s.mppi.updates = 1;
  s.mppi.samples = 3;
  s.ilqr.iterations = 2;
  return s;
}

SolverOptions oracle_preset(const std::string&, Optimizer o) {
  SolverOptions s;
  s.optimizer = o;
  s.boxddp.iterations = 10;
  s.boxddp.max_linesearch_iter = 3;
  s.mppi.updates = 1;
  s.mppi.samples = 50;
  s.ilqr.iterations = 20;
  return s;
}

void validate(const SolverOptions& o, int nx, int nu) {
  const auto& b = o.boxddp;
  MISO_CHECK(b.iterations >= 1, "box-ddp iterations must be >= 1 (got ", b.iterations, ")");
  MISO_CHECK(b.max_linesearch_iter >= 1, "box-ddp linesearch must be >= 1 (got ", b.max_linesearch_iter, ")");
  MISO_CHECK(b.linesearch_decay > 0 && b.linesearch_decay < 1, "box-ddp linesearch_decay must be in (0, 1)");
  MISO_CHECK(b.pnqp_iter >= 1, "box-ddp pnqp_iter must be >= 1");
  MISO_CHECK(b.not_improved_lim >= 0, "box-ddp not_improved_lim must be >= 0");
  const auto& m = o.mppi;
  MISO_CHECK(m.updates >= 1, "mppi updates must be >= 1 (got ", m.updates, ")");
  MISO_CHECK(m.samples >= 1, "mppi samples must be >= 1 (got ", m.samples, ")");
  MISO_CHECK(std::isfinite(m.lambda) && m.lambda > 0, "mppi lambda must be a positive finite number (got ", m.lambda, ")");
  MISO_CHECK(m.noise_sigma.empty() || static_cast<int>(m.noise_sigma.size()) == nu,
             "mppi noise_sigma needs one value per control dimension (", nu, "), got ", m.noise_sigma.size());
  for (double s : m.noise_sigma) MISO_CHECK(std::isfinite(s) && s >= 0, "mppi noise_sigma entries must be finite and >= 0");
  MISO_CHECK(o.ilqr.iterations >= 1, "ilqr iterations must be >= 1 (got ", o.ilqr.iterations, ")");
  MISO_CHECK(o.ilqr.state_trust_region.empty() || static_cast<int>(o.ilqr.state_trust_region.size()) == nx,
             "ilqr state_trust_region needs one value per state dimension (", nx, "), got ", o.ilqr.state_trust_region.size());
  MISO_CHECK(o.ilqr.input_trust_region.empty() || static_cast<int>(o.ilqr.input_trust_region.size()) == nu,
             "ilqr input_trust_region needs one value per control dimension (", nu, "), got ", o.ilqr.input_trust_region.size());
  for (double s : o.ilqr.state_trust_region) MISO_CHECK(std::isfinite(s) && s >= 0, "ilqr state_trust_region entries must be finite and >= 0");
  for (double s : o.ilqr.input_trust_region) MISO_CHECK(std::isfinite(s) && s >= 0, "ilqr input_trust_region entries must be finite and >= 0");
  MISO_CHECK(std::isfinite(o.wall_ms) && o.wall_ms >= 0, "wall-clock budget must be >= 0 ms (got ", o.wall_ms, ")");
}

}  // namespace miso
