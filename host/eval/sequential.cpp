// run_sequential (miso/sequential.hpp): episodes in parallel (OpenMP), each one sequential, every
// step one Planner::plan.
#include "miso/sequential.hpp"

#include <cmath>
#include <mutex>

#include "host/eval/environment.hpp"
#include "kernels/common/splitmix64.hpp"
#include "miso/error.hpp"
#include "miso/progress.hpp"
#include "miso/solve.hpp"
#include "miso/task_registry.hpp"
#include "miso/warm_start.hpp"

namespace miso {

int default_episode_steps(const std::string& task) { return find_task(task).traits.episode_steps; }

void mean_and_se(const std::vector<double>& v, double* mean, double* se) {
  const double n = static_cast<double>(v.size());
  double m = 0;
  for (double x : v) m += x;
  m = v.empty() ? 0 : m / n;
  double ss = 0;
  for (double x : v) ss += (x - m) * (x - m);
  *mean = m;
  *se = v.size() > 1 ? std::sqrt(ss / (n - 1)) / std::sqrt(n) : 0.0;
}

std::uint32_t step_stream_id(std::uint64_t seed, int step) {
  return static_cast<std::uint32_t>(splitmix64(seed * 0x100000001B3ull + static_cast<std::uint64_t>(step)));
}

namespace {

EpisodeLog run_episode(const SequentialOptions& o, const Planner& planner, int e, const TaskShape& sh, int steps) {
  const int NX = sh.nx, NU = sh.nu, H = sh.horizon;
  EpisodeLog log;
  log.seed = o.first_seed + static_cast<std::uint64_t>(e);
  auto env = host::make_environment(o.task, log.seed, o.plant);
  std::vector<double> x0(NX), ref((H + 1) * NX), ws_u(H * NU), ws_x((H + 1) * NX);
  std::vector<double> sol_u(H * NU), sol_x((H + 1) * NX);
  std::vector<float> wsu, wsx;
  ProblemBatch<float> pb;
  pb.task = o.task;
  pb.B = 1;
  pb.ids = {0};
  for (int s = 0; s < steps; ++s) {
    env->observe(x0.data(), ref.data());
    if (s == 0) zero_warm_start<double>(o.task, ws_u.data(), ws_x.data());
    else shift_warm_start<double>(o.task, sol_u.data(), sol_x.data(), x0.data(), ws_u.data(), ws_x.data());
    const StepInput in{x0.data(), ref.data(), ws_u.data(), ws_x.data(), e, s};
    pb.ids[0] = step_stream_id(log.seed, s);
    pb.x0.assign(x0.begin(), x0.end());
    pb.reference.assign(ref.begin(), ref.end());
    wsu.assign(ws_u.begin(), ws_u.end());  // the planner's float copies, their storage kept across steps
    wsx.assign(ws_x.begin(), ws_x.end());
    const SolveResult<float> r = planner.plan(pb, wsu.data(), wsx.data());
    const float* u = r.selected_controls(0);
    const float* x = r.selected_states(0);
    for (int i = 0; i < H * NU; ++i) sol_u[i] = u[i];
    for (int i = 0; i < (H + 1) * NX; ++i) sol_x[i] = x[i];
    if (o.on_step) o.on_step(in, r);
    log.step_costs.push_back(r.selected_cost(0));
    log.selected.push_back(r.selected[0]);
    env->step(sol_u.data(), sol_x.data());
  }
  double se = 0;
  mean_and_se(log.step_costs, &log.mean, &se);
  return log;
}

}  // namespace

SequentialSummary run_sequential(const SequentialOptions& o) {
  MISO_CHECK(o.planner.task.empty() || o.planner.task == o.task, "sequential: the planner's task '", o.planner.task,
             "' is not the episodes' task '", o.task, "'");
  PlannerOptions p = o.planner;
  p.task = o.task;
  return run_sequential(o, Planner(p));
}

SequentialSummary run_sequential(const SequentialOptions& o, const Planner& planner) {
  const TaskShape sh = task_shape(o.task);
  MISO_CHECK(planner.options().task == o.task, "sequential: the planner is for task '", planner.options().task,
             "', the episodes for '", o.task, "'");
  MISO_CHECK(o.episodes >= 1, "episodes must be >= 1 (got ", o.episodes, ")");
  MISO_CHECK(o.steps >= 0, "steps must be >= 0 (got ", o.steps, ")");
  host::check_plant(o.task, o.plant);
  const int steps = o.steps > 0 ? o.steps : default_episode_steps(o.task);
  SequentialSummary sum;
  sum.episodes.resize(o.episodes);
  Progress progress(o.task + " episodes", o.episodes, o.progress);
  std::mutex mu;
  std::string error;
#pragma omp parallel for schedule(dynamic)
  for (int e = 0; e < o.episodes; ++e) {
    try {
      sum.episodes[e] = run_episode(o, planner, e, sh, steps);
    } catch (const std::exception& ex) {
      std::lock_guard<std::mutex> lock(mu);
      if (error.empty()) error = "episode " + std::to_string(e) + ": " + ex.what();
    }
    progress.tick();
  }
  MISO_CHECK(error.empty(), error);
  std::vector<double> means;
  for (const auto& ep : sum.episodes) means.push_back(ep.mean);
  mean_and_se(means, &sum.mean, &sum.se);
  sum.n = o.episodes;
  return sum;
}

}  // namespace miso
