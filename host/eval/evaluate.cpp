// run_eval (miso/evaluate.hpp): methods as candidate proposers over a batch of instances, shared by
// the one-off setting (all logged instances at once) and the sequential one (one step at a time).
#include "miso/evaluate.hpp"

#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <sys/stat.h>

#include "miso/error.hpp"
#include "miso/initializer.hpp"
#include "miso/planner.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/progress.hpp"
#include "miso/sequential.hpp"
#include "miso/solve.hpp"
#include "miso/task_registry.hpp"
#include "miso/warm_start.hpp"

namespace miso {

Setting parse_setting(const std::string& s) {
  if (s == "one-off") return Setting::OneOff;
  if (s == "sequential") return Setting::Sequential;
  throw Error("unknown setting '" + s + "' (expected one-off or sequential)");
}
std::string setting_name(Setting s) { return s == Setting::OneOff ? "one-off" : "sequential"; }

std::vector<std::string> method_names() { return registered_initializer_names(); }

std::string model_path(const std::string& dir, const std::string& task, const std::string& name, int K) {
  const std::string base = dir + "/" + task + "/" + name;
  struct stat st;
  const std::string with_k = base + "-K" + std::to_string(K) + ".safetensors";
  return ::stat(with_k.c_str(), &st) == 0 ? with_k : base + ".safetensors";
}

namespace {

// B instances: x0 (B,NX), reference (B,H+1,NX), warm start (B,H,NU) and (B,H+1,NX), stream ids (B).
struct Instances {
  int B = 0;
  std::vector<float> x0, reference, ws_u, ws_x;
  std::vector<std::uint32_t> ids;
};

// The planner of one method of this evaluation (its initializer, the evaluation's budgets, mode, Λ, backend).
PlannerOptions planner_options(const EvalOptions& o, const std::string& initializer) {
  PlannerOptions p;
  p.task = o.task;
  p.initializer = initializer;
  p.K = o.K;
  p.models_dir = o.models_dir;
  p.perturb_sigma = o.perturb_sigma;
  p.seed = o.seed;
  p.online = o.online;
  p.oracle = o.oracle;
  p.mode = o.mode;
  p.violation_beta = o.violation_beta;
  p.backend = o.backend;
  return p;
}

// The evaluation's closed-loop test episodes (task, seeds, steps, plant, progress); the planner is the caller's.
SequentialOptions test_episodes(const EvalOptions& o) {
  SequentialOptions so;
  so.task = o.task;
  so.episodes = o.episodes;
  so.first_seed = o.first_seed;
  so.steps = o.steps;
  so.plant = o.plant;
  so.progress = o.progress;
  return so;
}

ProblemBatch<float> batch_of(const std::string& task, const Instances& in) {
  ProblemBatch<float> pb;
  pb.task = task;
  pb.B = in.B;
  pb.x0 = in.x0;
  pb.reference = in.reference;
  pb.ids = in.ids;
  return pb;
}

// MISO*'s guarantee is checked where the warm start is candidate 0 beside candidates of the initializer's own.
bool guarantees_warm_start(const Planner& p) { return p.warm_start_is_candidate_0() && p.proposes(); }

// Checks MISO*'s guarantee for one solve against the warm-start candidate (index 0) of that solve.
// Under a violation selection the guarantee is on Λ's score (multiple mode), not on J alone.
// episode < 0: a one-off instance.
void check_guarantee(const Planner& p, const SolveResult<float>& r, const float* refs /*(B,H+1,NX)*/, int episode = -1,
                     int step = -1) {
  if (!guarantees_warm_start(p)) return;
  const Selection<float>& selection = p.selection();
  const TaskViolationFn<float> violation = find_task(p.options().task).violation<float>();
  const size_t per_u = static_cast<size_t>(r.H) * r.nu, per_x = static_cast<size_t>(r.H + 1) * r.nx;
  auto score = [&](int b, size_t i) {
    if (selection.kind == Selection<float>::Kind::MinCost) return double(r.cost[i]);
    return double(r.cost[i]) + selection.beta * violation(r.controls.data() + i * per_u, r.states.data() + i * per_x,
                                                          refs + b * per_x);
  };
  for (int b = 0; b < r.B; ++b) {
    const size_t sel = static_cast<size_t>(b) * r.K + r.selected[b], ws = static_cast<size_t>(b) * r.K;
    const bool ok = p.options().mode == Mode::Multiple ? score(b, sel) <= score(b, ws)
                    : selection.kind != Selection<float>::Kind::MinCost || r.initial_cost[sel] <= r.initial_cost[ws];
    MISO_CHECK(ok, p.initializer().name, ": the warm-start guarantee failed at ",
               episode < 0 ? std::string("one-off")
                           : "sequential step " + std::to_string(step) + " of episode " + std::to_string(episode),
               " instance ", b, " (selected ", r.cost[sel], " vs warm start ", r.cost[ws], "): this is a bug");
  }
}

EvalRow finish_row(const std::string& name, int K, std::vector<double> values, const std::vector<int>& counts,
                   long long n_sel, long long not_worse) {
  EvalRow row;
  row.method = name;
  row.K = K;
  mean_and_se(values, &row.mean, &row.se);
  row.n = static_cast<int>(values.size());
  row.values = std::move(values);
  row.share_not_worse_than_warm_start = n_sel > 0 ? double(not_worse) / double(n_sel) : 0.0;
  for (int c : counts) row.argmin_frequency.push_back(n_sel > 0 ? double(c) / double(n_sel) : 0.0);
  return row;
}

// The one-off instances: every step of warm-start closed-loop test episodes (the online budget,
// on the evaluation's backend).
Instances logged_instances(const EvalOptions& o, const TaskShape& sh) {
  SequentialOptions so = test_episodes(o);
  so.planner = planner_options(o, "warm-start");
  so.planner.mode = Mode::Single;
  so.planner.violation_beta = -1;
  const int steps = o.steps > 0 ? o.steps : default_episode_steps(o.task);
  const int NX = sh.nx, NU = sh.nu, H = sh.horizon;
  Instances in;
  in.B = o.episodes * steps;
  in.x0.resize(static_cast<size_t>(in.B) * NX);
  in.reference.resize(static_cast<size_t>(in.B) * (H + 1) * NX);
  in.ws_u.resize(static_cast<size_t>(in.B) * H * NU);
  in.ws_x.resize(static_cast<size_t>(in.B) * (H + 1) * NX);
  in.ids.resize(in.B);
  so.on_step = [&](const StepInput& s, const SolveResult<float>&) {
    const size_t row = static_cast<size_t>(s.episode) * steps + s.step;
    std::copy(s.x0, s.x0 + NX, in.x0.begin() + row * NX);
    std::copy(s.reference, s.reference + (H + 1) * NX, in.reference.begin() + row * (H + 1) * NX);
    std::copy(s.ws_controls, s.ws_controls + H * NU, in.ws_u.begin() + row * H * NU);
    std::copy(s.ws_states, s.ws_states + (H + 1) * NX, in.ws_x.begin() + row * (H + 1) * NX);
    in.ids[row] = step_stream_id(o.first_seed + s.episode, s.step);
  };
  run_sequential(so);
  return in;
}

std::vector<EvalRow> eval_one_off(const EvalOptions& o, const std::vector<Planner>& planners, const Planner& warm_start,
                                  const TaskShape& sh) {
  const Instances in = logged_instances(o, sh);
  const ProblemBatch<float> pb = batch_of(o.task, in);
  const auto ws_result = warm_start.plan(pb, in.ws_u.data(), in.ws_x.data());
  std::vector<EvalRow> rows;
  for (const Planner& p : planners) {
    const auto r = p.plan(pb, in.ws_u.data(), in.ws_x.data());
    check_guarantee(p, r, pb.reference.data());
    std::vector<double> values(in.B);
    std::vector<int> counts(r.K, 0);
    long long not_worse = 0;
    for (int b = 0; b < in.B; ++b) {
      values[b] = r.selected_cost(b);
      ++counts[r.selected[b]];
      not_worse += r.selected_cost(b) <= ws_result.selected_cost(b);
    }
    rows.push_back(finish_row(p.initializer().name, r.K, std::move(values), counts, in.B, not_worse));
    if (o.progress) std::fprintf(stderr, "eval %s one-off: %s done\n", o.task.c_str(), p.initializer().name.c_str());
  }
  return rows;
}

std::vector<EvalRow> eval_sequential(const EvalOptions& o, const std::vector<Planner>& planners, const Planner& warm_start,
                                     const TaskShape& sh) {
  std::vector<EvalRow> rows;
  for (const Planner& p : planners) {
    SequentialOptions so = test_episodes(o);
    std::mutex mu;
    std::vector<int> counts;
    long long n_sel = 0, not_worse = 0;
    so.on_step = [&](const StepInput& s, const SolveResult<float>& r) {
      ProblemBatch<float> pb;  // this step's problem in float: the guarantee's reference, the warm start's solve
      pb.task = o.task;
      pb.B = 1;
      pb.x0.assign(s.x0, s.x0 + sh.nx);
      pb.reference.assign(s.reference, s.reference + (sh.horizon + 1) * sh.nx);
      pb.ids = {step_stream_id(o.first_seed + s.episode, s.step)};
      check_guarantee(p, r, pb.reference.data(), s.episode, s.step);
      // The warm start solved alone at the same state: what the warm-start method would return here
      // (for the warm-start method itself, that is this very solve).
      double alone_cost = r.selected_cost(0);
      if (p.proposes() || p.initializer().oracle_budget) {
        const std::vector<float> wsu(s.ws_controls, s.ws_controls + sh.horizon * sh.nu),
            wsx(s.ws_states, s.ws_states + (sh.horizon + 1) * sh.nx);
        alone_cost = warm_start.plan(pb, wsu.data(), wsx.data()).selected_cost(0);
      }
      std::lock_guard<std::mutex> lock(mu);
      if (counts.empty()) counts.assign(r.K, 0);
      ++counts[r.selected[0]];
      ++n_sel;
      not_worse += r.selected_cost(0) <= alone_cost;
    };
    const SequentialSummary sum = run_sequential(so, p);
    std::vector<double> values;
    for (const auto& e : sum.episodes) values.push_back(e.mean);
    rows.push_back(finish_row(p.initializer().name, static_cast<int>(counts.size()), std::move(values), counts, n_sel, not_worse));
  }
  return rows;
}

}  // namespace

nlohmann::json EvalReport::to_json() const {
  nlohmann::json rs = nlohmann::json::array();
  for (const auto& r : rows)
    rs.push_back({{"method", r.method}, {"K", r.K}, {"mean", r.mean}, {"se", r.se}, {"n", r.n},
                  {"share_not_worse_than_warm_start", r.share_not_worse_than_warm_start},
                  {"argmin_frequency", r.argmin_frequency}, {"values", r.values}});
  nlohmann::json j = {{"task", options.task}, {"setting", setting_name(options.setting)}, {"mode", mode_name(options.mode)},
                      {"K", options.K}, {"episodes", options.episodes}, {"first_seed", options.first_seed},
                      {"optimizer", optimizer_name(options.online.optimizer)}, {"rows", rs}};
  if (!options.plant.empty() && options.plant != "model") j["plant"] = options.plant;  // the task's own plant: no key
  if (options.backend != Backend::Cpu) j["backend"] = backend_name(options.backend);  // the CPU: no key (older reports)
  return j;
}

EvalReport run_eval(const EvalOptions& o) {
  const TaskShape sh = task_shape(o.task);
  MISO_CHECK(!o.methods.empty(), "eval: no methods given");
  MISO_CHECK(o.K >= 1, "eval: K must be >= 1 (got ", o.K, ")");
  MISO_CHECK(o.episodes >= 1, "eval: episodes must be >= 1 (got ", o.episodes, ")");
  MISO_CHECK(std::isfinite(o.perturb_sigma) && o.perturb_sigma >= 0, "eval: perturbation sigma must be >= 0");
  validate(o.online, sh.nx, sh.nu);
  validate(o.oracle, sh.nx, sh.nu);
  std::vector<Planner> planners;  // made (models loaded) before anything runs
  for (const auto& name : o.methods) planners.emplace_back(planner_options(o, name));
  const Planner warm_start(planner_options(o, "warm-start"));  // "not worse than the warm start" is against this
  EvalReport rep;
  rep.options = o;
  rep.rows = o.setting == Setting::OneOff ? eval_one_off(o, planners, warm_start, sh) : eval_sequential(o, planners, warm_start, sh);
  return rep;
}

}  // namespace miso
