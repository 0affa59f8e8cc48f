// run_datagen / merge_datasets (miso/datagen.hpp).
#include "miso/datagen.hpp"

#include <algorithm>
#include <climits>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sys/stat.h>

#include "host/io/dataset.hpp"
#include "host/io/json_checked.hpp"
#include "miso/atomic_file.hpp"
#include "miso/error.hpp"
#include "miso/problem_file.hpp"
#include "miso/progress.hpp"
#include "miso/sequential.hpp"
#include "miso/solve.hpp"
#include "miso/task_registry.hpp"

namespace miso {

namespace {

bool file_exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

nlohmann::json solver_json(const SolverOptions& o) {
  nlohmann::json j = {{"optimizer", optimizer_name(o.optimizer)},
          {"boxddp", {o.boxddp.iterations, o.boxddp.max_linesearch_iter}},
          {"mppi", {o.mppi.updates, o.mppi.samples, o.mppi.lambda, o.mppi.noise_sigma, o.mppi.seed}},
          {"ilqr", {o.ilqr.iterations, o.ilqr.state_trust_region, o.ilqr.input_trust_region}},
          {"wall_ms", o.wall_ms}};
  // CEM's settings only where it runs: partial files of the other optimizers made before CEM still resume
  if (o.optimizer == Optimizer::Cem)
    j["cem"] = {o.cem.iterations, o.cem.samples, o.cem.elite_fraction, o.cem.momentum, o.cem.init_std, o.cem.seed};
  return j;
}

// What a partial file must agree with to be resumed.
nlohmann::json config_json(const DatagenOptions& o, int steps) {
  nlohmann::json j = {{"task", o.task}, {"seed_begin", o.seed_begin}, {"seed_end", o.seed_end}, {"steps", steps},
          {"online", solver_json(o.online)}, {"oracle", solver_json(o.oracle)}};
  if (o.backend != Backend::Cpu) j["backend"] = backend_name(o.backend);  // the CPU: no key (older partial files resume)
  return j;
}

// Pass 1 + pass 2 for episodes [s0, s1): rows in (episode, step) order.
io::Dataset generate_chunk(const DatagenOptions& o, std::uint64_t s0, std::uint64_t s1, int steps, DatagenReport& report) {
  const TaskShape sh = task_shape(o.task);
  const int NX = sh.nx, NU = sh.nu, H = sh.horizon;
  const int E = static_cast<int>(s1 - s0);
  io::Dataset d = io::make_dataset(o.task, static_cast<int64_t>(E) * steps);
  d.episode.assign(d.n, 0);
  d.step.assign(d.n, 0);
  SequentialOptions so;
  so.task = o.task;
  so.episodes = E;
  so.first_seed = s0;
  so.steps = steps;
  so.planner.online = o.online;  // the warm start alone (the planner's default initializer)
  so.planner.backend = o.backend;
  so.on_step = [&](const StepInput& in, const SolveResult<float>&) {
    const size_t row = static_cast<size_t>(in.episode) * steps + in.step;  // each row written by one thread
    std::copy(in.x0, in.x0 + NX, d.current_state.begin() + row * NX);
    std::copy(in.reference, in.reference + (H + 1) * NX, d.reference.begin() + row * (H + 1) * NX);
    std::copy(in.ws_controls, in.ws_controls + H * NU, d.warm_start_input_trajectory.begin() + row * H * NU);
    std::copy(in.ws_states, in.ws_states + (H + 1) * NX, d.warm_start_state_trajectory.begin() + row * (H + 1) * NX);
    d.episode[row] = static_cast<int64_t>(s0) + in.episode;
    d.step[row] = in.step;
  };
  run_sequential(so);

  // Pass 2: the oracle from the logged warm start, one candidate per instance.
  ProblemBatch<float> pb;
  pb.task = o.task;
  pb.B = static_cast<int>(d.n);
  pb.x0 = d.current_state;
  pb.reference = d.reference;
  pb.ids.resize(pb.B);
  // MPPI noise for the oracle: keyed by (episode, step) like pass 1, xor-ed so the two passes draw different streams.
  for (int i = 0; i < pb.B; ++i) pb.ids[i] = step_stream_id(static_cast<std::uint64_t>(d.episode[i]), static_cast<int>(d.step[i])) ^ 0x5bd1e995u;
  PlannerOptions oracle;  // the warm start alone with the oracle's budget
  oracle.task = o.task;
  oracle.initializer = "oracle";
  oracle.online = o.online;
  oracle.oracle = o.oracle;
  oracle.backend = o.backend;
  const SolveResult<float> r = Planner(oracle).plan(pb, d.warm_start_input_trajectory.data(), d.warm_start_state_trajectory.data());
  d.input_trajectory = r.controls;
  d.state_trajectory = r.states;
  report.generated += pb.B;
  for (int i = 0; i < pb.B; ++i) report.oracle_no_progress += !(r.cost[i] < r.initial_cost[i]);
  return d;
}

}  // namespace

// The chunk loop of run_datagen (which adds the oracle check).
static bool run_datagen_chunks(const DatagenOptions& o, DatagenReport& report);

DatagenOptions default_datagen_options(const std::string& task) {
  DatagenOptions o;
  o.task = task;
  const Optimizer opt = default_optimizer(task);
  o.online = online_preset(task, opt);
  o.oracle = oracle_preset(task, opt);
  return o;
}

bool run_datagen(const DatagenOptions& o, DatagenReport* report_out) {
  DatagenReport report;
  const bool complete = run_datagen_chunks(o, report);
  if (o.progress && report.generated > 0 && 2 * report.oracle_no_progress > report.generated)
    std::fprintf(stderr,
                 "datagen: note: the oracle did not lower the warm start's cost on %lld of %lld instances (their labels "
                 "are the warm starts): fine if those warm starts are already optimal, otherwise the oracle's budget "
                 "(iterations, line-search trials, samples, noise) is too small for %s\n",
                 static_cast<long long>(report.oracle_no_progress), static_cast<long long>(report.generated), o.task.c_str());
  if (report_out) *report_out = report;
  return complete;
}

static bool run_datagen_chunks(const DatagenOptions& o, DatagenReport& report) {
  const TaskShape sh = task_shape(o.task);
  MISO_CHECK(o.seed_end > o.seed_begin, "datagen: the seed range [", o.seed_begin, ", ", o.seed_end, ") is empty");
  // The dataset's episode column is int64: seeds from 2^63 on would be stored negative.
  MISO_CHECK(o.seed_end <= kMaxDatagenSeedEnd, "datagen: the seed range [", o.seed_begin, ", ", o.seed_end,
             ") goes past 2^63 = ", kMaxDatagenSeedEnd, " (episode seeds are stored as int64)");
  MISO_CHECK(!o.out.empty(), "datagen: no output path");
  MISO_CHECK(o.chunk_episodes >= 1, "datagen: chunk_episodes must be >= 1 (got ", o.chunk_episodes, ")");
  MISO_CHECK(o.steps >= 0, "datagen: steps must be >= 0 (0: the task's episode length; got ", o.steps, ")");
  validate(o.online, sh.nx, sh.nu);
  validate(o.oracle, sh.nx, sh.nu);
  MISO_CHECK(o.online.wall_ms == 0 && o.oracle.wall_ms == 0,
             "datagen needs iteration budgets, not wall-clock ones, so that a rerun reproduces the data");
  const int steps = o.steps > 0 ? o.steps : default_episode_steps(o.task);
  MISO_CHECK(static_cast<int64_t>(o.chunk_episodes) * steps <= INT_MAX, "datagen: a chunk of ", o.chunk_episodes, " episodes x ",
             steps, " steps is more instances than one batch holds (", INT_MAX, ")");
  // The checkpoint is one file: the dataset so far, with the options it was made with in its metadata
  // (written atomically together). Older runs kept the options in a sidecar OUT.partial.json.
  const std::string partial = o.out + ".partial", sidecar = o.out + ".partial.json";
  const nlohmann::json config = config_json(o, steps);
  const char* kConfigKey = "miso_datagen";

  io::Dataset done = io::make_dataset(o.task, 0);
  std::uint64_t next = o.seed_begin;
  if (file_exists(partial)) {
    std::map<std::string, std::string> meta;
    try {
      done = io::load_dataset(partial, &meta);
    } catch (const Error& e) {
      throw Error(std::string(e.what()) + " (the checkpoint of an interrupted datagen: delete it to start over)");
    }
    nlohmann::json made_with;
    if (meta.count(kConfigKey)) {
      made_with = io::parse_json_strict(meta.at(kConfigKey), "datagen: " + partial + " metadata '" + std::string(kConfigKey) + "'");
    } else {
      MISO_CHECK(file_exists(sidecar), "datagen: ", partial, " records no options and has no ", sidecar,
                 " beside it; delete it to start over");
      made_with = read_json_file(sidecar);
    }
    MISO_CHECK(made_with == config, "datagen: ", partial,
               " was made with other options (task, seeds, steps or budgets); rerun with the same options or delete it");
    MISO_CHECK(done.task == o.task && done.n % steps == 0, "datagen: ", partial, " holds a partial episode; delete it to start over");
    next = o.seed_begin + static_cast<std::uint64_t>(done.n / steps);
    if (o.progress) std::fprintf(stderr, "datagen: resuming %s at episode seed %llu (%lld instances kept)\n",
                                 o.out.c_str(), static_cast<unsigned long long>(next), static_cast<long long>(done.n));
  }
  Progress progress("datagen " + o.task + " episodes", static_cast<long long>(o.seed_end - o.seed_begin), o.progress);
  progress.tick(static_cast<long long>(next - o.seed_begin));
  int chunks = 0;
  while (next < o.seed_end) {
    // Not next + chunk, which wraps around near 2^64.
    const std::uint64_t per_chunk = static_cast<std::uint64_t>(o.chunk_episodes);
    const std::uint64_t stop = o.seed_end - next > per_chunk ? next + per_chunk : o.seed_end;
    io::Dataset chunk = generate_chunk(o, next, stop, steps, report);
    if (done.n == 0) done = std::move(chunk);  // an empty dataset has no episode column to keep
    else io::append_dataset(done, chunk);
    progress.tick(static_cast<long long>(stop - next));
    next = stop;
    if (next < o.seed_end) {  // checkpoint: rows and options in one atomic write
      io::save_dataset(partial, done, {{kConfigKey, config.dump()}});
      if (o.stop_after_chunks > 0 && ++chunks >= o.stop_after_chunks) return false;
    }
  }
  io::save_dataset(o.out, done);
  std::remove(partial.c_str());
  std::remove(sidecar.c_str());  // an older run's
  remove_orphan_temp_files(partial);  // killed checkpoint writes this run did not redo
  remove_orphan_temp_files(sidecar);
  return true;
}

void merge_datasets(const std::vector<std::string>& shards, const std::string& out) {
  MISO_CHECK(!shards.empty(), "merge: no shard files given");
  std::vector<io::Dataset> parts;
  for (const auto& s : shards) {
    parts.push_back(io::load_dataset(s));
    MISO_CHECK(parts.back().task == parts.front().task, "merge: ", s, " is task '", parts.back().task, "' but ",
               shards.front(), " is '", parts.front().task, "'");
    MISO_CHECK(!parts.back().episode.empty(), "merge: ", s, " has no episode column");
  }
  std::vector<size_t> order(parts.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return parts[a].episode.empty() || parts[b].episode.empty() ? a < b : parts[a].episode.front() < parts[b].episode.front();
  });
  io::Dataset all = io::make_dataset(parts.front().task, 0);
  int64_t last = -1;
  for (size_t i : order) {
    if (parts[i].n == 0) continue;
    const auto [lo, hi] = std::minmax_element(parts[i].episode.begin(), parts[i].episode.end());
    MISO_CHECK(*lo > last, "merge: ", shards[i], " repeats or interleaves episode seeds with another shard (", *lo,
               " <= ", last, ")");
    last = *hi;
    if (all.n == 0) all = parts[i];
    else io::append_dataset(all, parts[i]);
  }
  io::save_dataset(out, all);
}

}  // namespace miso
