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

Selection<float> selection_of(const EvalOptions& o) {
  return violation_selection<float>(o.violation_beta >= 0 ? o.violation_beta : find_task(o.task).traits.violation_beta);
}

// B instances: x0 (B,NX), reference (B,H+1,NX), warm start (B,H,NU) and (B,H+1,NX), stream ids (B).
struct Instances {
  int B = 0;
  std::vector<float> x0, reference, ws_u, ws_x;
  std::vector<std::uint32_t> ids;
};

// One initializer of this evaluation: its row of the table and its proposer (empty: the warm start alone).
struct Method {
  std::string name;
  const InitializerEntry* entry = nullptr;
  Proposer propose;
  bool with_warm_start() const { return entry->with_warm_start; }  // the warm start is candidate 0
  bool oracle() const { return entry->oracle_budget; }             // solved with the oracle budget
};

Method make_method(const EvalOptions& o, const std::string& name) {
  Method m;
  m.name = name;
  m.entry = &find_initializer(name);
  InitializerSetup s;
  s.task = o.task;
  s.shape = task_shape(o.task);
  s.K = o.K;
  s.models_dir = o.models_dir;
  s.perturb_sigma = o.perturb_sigma;
  s.seed = o.seed;
  m.propose = make_proposer(*m.entry, s);
  return m;
}

InitializerInput input_of(const Instances& in) {
  InitializerInput v;
  v.B = in.B;
  v.x0 = in.x0.data();
  v.reference = in.reference.data();
  v.ws_controls = in.ws_u.data();
  v.ws_states = in.ws_x.data();
  v.ids = in.ids.data();
  return v;
}

// The method's own candidates (B, K, H, NU), K its proposals at the evaluation's K.
std::vector<float> propose(const Method& m, const Instances& in, int K_eval, int H, int NU, int& K) {
  K = initializer_proposals(*m.entry, K_eval);
  std::vector<float> c = m.propose(input_of(in));
  MISO_CHECK(c.size() == static_cast<size_t>(in.B) * K * H * NU, "initializer '", m.name, "' returned ", c.size(),
             " values, expected B * K * H * NU = ", in.B, " * ", K, " * ", H, " * ", NU);
  return c;
}

// Candidates of a method for the instances, the warm start in front for MISO*; the warm start
// alone for a method that proposes nothing.
std::vector<float> candidates_for(const Method& m, const Instances& in, int K_eval, int H, int NU, int& K) {
  if (!m.propose) {
    K = 1;
    return in.ws_u;
  }
  std::vector<float> c = propose(m, in, K_eval, H, NU, K);
  if (!m.with_warm_start()) return c;
  c = with_warm_start_candidate<float>(c, in.B, K, in.ws_u, H, NU);
  ++K;
  return c;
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

// What checking MISO*'s guarantee needs, looked up once per evaluation.
struct GuaranteeCheck {
  Selection<float> selection;
  TaskViolationFn<float> violation;
  Mode mode;
  explicit GuaranteeCheck(const EvalOptions& o)
      : selection(selection_of(o)), violation(find_task(o.task).violation<float>()), mode(o.mode) {}
};

// Checks MISO*'s guarantee for one solve against the warm-start candidate (index 0) of that solve.
// Under a violation selection the guarantee is on Λ's score (multiple mode), not on J alone.
// episode < 0: a one-off instance.
void check_guarantee(const Method& m, const SolveResult<float>& r, const float* refs /*(B,H+1,NX)*/, const GuaranteeCheck& g,
                     int episode = -1, int step = -1) {
  if (!m.with_warm_start() || !m.propose) return;  // the warm start alone: nothing to check
  const Selection<float>& selection = g.selection;
  const TaskViolationFn<float> violation = g.violation;
  const size_t per_u = static_cast<size_t>(r.H) * r.nu, per_x = static_cast<size_t>(r.H + 1) * r.nx;
  auto score = [&](int b, size_t i) {
    if (selection.kind == Selection<float>::Kind::MinCost) return double(r.cost[i]);
    return double(r.cost[i]) + selection.beta * violation(r.controls.data() + i * per_u, r.states.data() + i * per_x,
                                                          refs + b * per_x);
  };
  for (int b = 0; b < r.B; ++b) {
    const size_t sel = static_cast<size_t>(b) * r.K + r.selected[b], ws = static_cast<size_t>(b) * r.K;
    const bool ok = g.mode == Mode::Multiple ? score(b, sel) <= score(b, ws)
                    : selection.kind != Selection<float>::Kind::MinCost || r.initial_cost[sel] <= r.initial_cost[ws];
    MISO_CHECK(ok, m.name, ": the warm-start guarantee failed at ",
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

// The one-off instances: every step of warm-start closed-loop test episodes.
Instances logged_instances(const EvalOptions& o, const TaskShape& sh) {
  SequentialOptions so;
  so.task = o.task;
  so.episodes = o.episodes;
  so.first_seed = o.first_seed;
  so.steps = o.steps;
  so.plant = o.plant;
  so.solver = o.online;
  so.progress = o.progress;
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

std::vector<EvalRow> eval_one_off(const EvalOptions& o, std::vector<Method>& methods, const TaskShape& sh) {
  const Instances in = logged_instances(o, sh);
  const ProblemBatch<float> pb = batch_of(o.task, in);
  const Selection<float> selection = selection_of(o);
  const GuaranteeCheck guarantee(o);
  const auto ws_result = solve<float>(pb, in.ws_u.data(), 1, o.online, o.mode, selection);
  std::vector<EvalRow> rows;
  for (const Method& m : methods) {
    int K = 0;
    const std::vector<float> c = candidates_for(m, in, o.K, sh.horizon, sh.nu, K);
    const auto r = solve<float>(pb, c.data(), K, m.oracle() ? o.oracle : o.online, o.mode, selection);
    check_guarantee(m, r, pb.reference.data(), guarantee);
    std::vector<double> values(in.B);
    std::vector<int> counts(K, 0);
    long long not_worse = 0;
    for (int b = 0; b < in.B; ++b) {
      values[b] = r.selected_cost(b);
      ++counts[r.selected[b]];
      not_worse += r.selected_cost(b) <= ws_result.selected_cost(b);
    }
    rows.push_back(finish_row(m.name, K, std::move(values), counts, in.B, not_worse));
    if (o.progress) std::fprintf(stderr, "eval %s one-off: %s done\n", o.task.c_str(), m.name.c_str());
  }
  return rows;
}

std::vector<EvalRow> eval_sequential(const EvalOptions& o, std::vector<Method>& methods, const TaskShape& sh) {
  std::vector<EvalRow> rows;
  const Selection<float> selection = selection_of(o);
  const GuaranteeCheck guarantee(o);
  for (const Method& m : methods) {
    SequentialOptions so;
    so.task = o.task;
    so.episodes = o.episodes;
    so.first_seed = o.first_seed;
    so.steps = o.steps;
    so.plant = o.plant;
    so.solver = m.oracle() ? o.oracle : o.online;
    so.mode = o.mode;
    so.violation_beta = o.violation_beta;
    so.progress = o.progress;
    so.include_warm_start = m.with_warm_start();
    if (m.propose)
      so.proposer = [&](const StepInput& s, int& K) {
        Instances one;
        one.B = 1;
        one.x0.assign(s.x0, s.x0 + sh.nx);
        one.reference.assign(s.reference, s.reference + (sh.horizon + 1) * sh.nx);
        one.ws_u.assign(s.ws_controls, s.ws_controls + sh.horizon * sh.nu);
        one.ws_x.assign(s.ws_states, s.ws_states + (sh.horizon + 1) * sh.nx);
        one.ids = {step_stream_id(o.first_seed + s.episode, s.step)};
        const std::vector<float> c = propose(m, one, o.K, sh.horizon, sh.nu, K);
        return std::vector<double>(c.begin(), c.end());
      };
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
      check_guarantee(m, r, pb.reference.data(), guarantee, s.episode, s.step);
      // The warm start solved alone at the same state: what the warm-start method would return here
      // (for the warm-start method itself, that is this very solve).
      double alone_cost = r.selected_cost(0);
      if (m.propose || m.oracle()) {
        const std::vector<float> ws(s.ws_controls, s.ws_controls + sh.horizon * sh.nu);
        alone_cost = solve<float>(pb, ws.data(), 1, o.online, o.mode, selection).selected_cost(0);
      }
      std::lock_guard<std::mutex> lock(mu);
      if (counts.empty()) counts.assign(r.K, 0);
      ++counts[r.selected[0]];
      ++n_sel;
      not_worse += r.selected_cost(0) <= alone_cost;
    };
    const SequentialSummary sum = run_sequential(so);
    std::vector<double> values;
    for (const auto& e : sum.episodes) values.push_back(e.mean);
    rows.push_back(finish_row(m.name, static_cast<int>(counts.size()), std::move(values), counts, n_sel, not_worse));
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
  std::vector<Method> methods;
  for (const auto& name : o.methods) methods.push_back(make_method(o, name));
  EvalReport rep;
  rep.options = o;
  rep.rows = o.setting == Setting::OneOff ? eval_one_off(o, methods, sh) : eval_sequential(o, methods, sh);
  return rep;
}

}  // namespace miso
