// `miso eval`: every initializer on a task, one-off or sequential, single or multiple optimizers;
// a table on stdout, JSON, and SVG pictures (argmin heatmap; cost vs K with --K-sweep). Under mpirun
// each rank evaluates one contiguous block of the episodes and rank 0 merges and writes everything
// (host/dist/eval_dist.hpp): the same JSON as one process.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>

#include "bundled_models.hpp"
#include "command_registry.hpp"
#include "eval_table.hpp"
#include "host/dist/eval_dist.hpp"
#include "miso/error.hpp"
#include "miso/evaluate.hpp"
#include "miso/initializer.hpp"
#include "miso/problem_file.hpp"
#include "miso/task_registry.hpp"
#include "plot/svg.hpp"
#include "backend_cli.hpp"
#include "solver_cli.hpp"

namespace miso::tools {

void print_eval_table(const EvalReport& r, std::FILE* out) {
  std::fprintf(out, "%s, %s, %s optimizer%s (%s%s), K = %d, %d episodes\n", r.options.task.c_str(),
               setting_name(r.options.setting).c_str(), mode_name(r.options.mode).c_str(),
               r.options.mode == Mode::Multiple ? "s" : "", optimizer_name(r.options.online.optimizer).c_str(),
               r.options.backend == Backend::Cuda ? ", on the GPU" : "", r.options.K, r.options.episodes);
  std::fprintf(out, "  %-20s %5s %12s %10s %7s %14s\n", "method", "K", "mean cost", "+- SE", "n", "<= warm start");
  for (const auto& row : r.rows)
    std::fprintf(out, "  %-20s %5d %12.6g %10.3g %7d %13.1f%%\n", row.method.c_str(), row.K, row.mean, row.se, row.n,
                 100.0 * row.share_not_worse_than_warm_start);
}

void write_argmin_heatmap(const EvalReport& r, const std::string& path) {
  plot::Heatmap h;
  h.title = r.options.task + ": how often each candidate is selected";
  h.xlabel = "candidate index (MISO*: 0 is the warm start)";
  size_t cols = 0;
  for (const auto& row : r.rows) cols = std::max(cols, row.argmin_frequency.size());
  for (size_t c = 0; c < cols; ++c) h.col_labels.push_back(std::to_string(c));
  for (const auto& row : r.rows) {
    if (row.argmin_frequency.size() < 2) continue;
    h.row_labels.push_back(row.method);
    auto v = row.argmin_frequency;
    v.resize(cols, 0.0);
    h.values.push_back(v);
  }
  plot::write_heatmap(path, h);
}

}  // namespace miso::tools

namespace {

struct EvalFlags {
  std::string task, setting = "one-off", mode = "single", methods = "warm-start,miso-wta,miso-wta-star", models, json, svg;
  std::string plant;  // --plant: empty is the task's own
  std::string backend = "cpu";
  int K = 32, episodes = 20, episode_block = 0;
  std::optional<int> steps;               // unset: the task's episode length
  std::vector<int> k_sweep;
  unsigned long long first_seed = 1000000;
  double sigma = 0.01;
  std::optional<double> violation_beta;   // unset: the task's
  miso::tools::SolverFlags solver;
};

// Every flag's range, in one place, before anything runs.
void check_eval_flags(const EvalFlags& f) {
  MISO_CHECK(f.K >= 1, "--K must be >= 1 (got ", f.K, ")");
  for (int k : f.k_sweep) MISO_CHECK(k >= 1, "--K-sweep values must be >= 1 (got ", k, ")");
  MISO_CHECK(f.episodes >= 1, "--episodes must be >= 1 (got ", f.episodes, ")");
  MISO_CHECK(!f.steps || *f.steps >= 1, "--steps must be >= 1 (got ", f.steps.value_or(0), "; leave it out for the task's episode length)");
  MISO_CHECK(f.episode_block >= 0, "--episode-block must be >= 0 (got ", f.episode_block, "; 0: one block)");
  MISO_CHECK(std::isfinite(f.sigma) && f.sigma >= 0, "--perturb-sigma must be a finite number >= 0 (got ", f.sigma, ")");
  MISO_CHECK(!f.violation_beta || (std::isfinite(*f.violation_beta) && *f.violation_beta >= 0),
             "--violation-beta must be a finite number >= 0 (got ", f.violation_beta.value_or(0), "; leave it out for the task's)");
}

// Help text of --methods: the initializers registered when the tool started (a user's included),
// each with what it proposes and whether it reads a model.
std::string methods_option_help_text() {
  std::string h = "comma-separated initializers:";
  for (const std::string& name : miso::registered_initializer_names()) {
    const miso::InitializerEntry& e = miso::find_initializer(name);
    const int k1 = miso::initializer_candidates(e, 1), k2 = miso::initializer_candidates(e, 2);
    h += "\n  " + name + (e.description.empty() ? "" : ": " + e.description) + " (" +
         (k1 == k2 ? std::to_string(k1) + (k1 == 1 ? " candidate" : " candidates")
                    : std::string(e.with_warm_start ? "K + 1" : "K") + " candidates") +
         (e.model.empty() ? "" : ", model " + e.model) + ")";
  }
  return h;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  size_t a = 0;
  while (a <= s.size()) {
    const size_t b = s.find(',', a);
    const std::string t = s.substr(a, b == std::string::npos ? std::string::npos : b - a);
    if (!t.empty()) out.push_back(t);
    if (b == std::string::npos) break;
    a = b + 1;
  }
  return out;
}

MISO_COMMAND(
    "eval",
    "Evaluate initializers (--methods: the registered ones, see miso/initializer.hpp; *-star adds the warm start as "
    "candidate 0). Reports "
    "mean +- SE of the optimizer's objective (one-off: over instances of warm-start test episodes; sequential: over "
    "episodes), the share of instances not worse than the warm start, and how often each candidate was selected. "
    "Under `mpirun -np N` the episodes are split into one block per rank; rank 0 prints and writes the merged report.",
    [](CLI::App& sub) {
      auto f = std::make_shared<EvalFlags>();
      sub.add_option("--task", f->task, ::miso::tools::task_option_help())->required();
      sub.add_option("--setting", f->setting, "one-off | sequential")->capture_default_str();
      sub.add_option("--mode", f->mode, "single | multiple")->capture_default_str();
      sub.add_option("--methods", f->methods, methods_option_help_text())->capture_default_str();
      sub.add_option("--K", f->K, "candidates per method")->capture_default_str();
      sub.add_option("--K-sweep", f->k_sweep, "evaluate at each K (comma separated) and plot cost vs K")->delimiter(',');
      sub.add_option("--models", f->models, "model directory (<dir>/<task>/<method>[-K<K>].safetensors); default: the bundled models");
      sub.add_option("--episodes", f->episodes, "test episodes")->capture_default_str();
      sub.add_option("--seed,--episode-seed", f->first_seed, "seed of the first test episode (training data uses lower seeds)")->capture_default_str();
      sub.add_option("--steps", f->steps, "steps per episode (default: the task's episode length)");
      sub.add_option("--episode-block", f->episode_block,
                     "evaluate the episodes in consecutive blocks of about N (one-off: whole groups of 4 episodes, where "
                     "a block's instances sit in the batch as in one block, so the merged report is the same) and merge "
                     "them; bounds the one-off memory, which grows with episodes x steps (0: one block)")
          ->capture_default_str();
      sub.add_option("--violation-beta", f->violation_beta,
                     "selection: argmin J + beta * violation (control box + the task's constraint_violation); "
                     "default: the task's (0 = argmin J)");
      sub.add_option("--perturb-sigma", f->sigma, "std of the perturbation baselines' noise")->capture_default_str();
      sub.add_option("--json", f->json, "write the report here");
      sub.add_option("--plant", f->plant, "the closed loop's plant (sequential episodes, and the episodes one-off instances are logged from): model (the task's own, default) or another the task has (reacher: mujoco, MuJoCo itself, where miso is built with it)");
      sub.add_option("--svg", f->svg, "write pictures here (argmin heatmap; with --K-sweep the cost-vs-K chart, heatmap beside)");
      miso::tools::add_solver_flags(sub, f->solver, "--noise-seed");
      miso::tools::add_backend_flag(sub, f->backend);
      return [f]() {
        check_eval_flags(*f);
        const miso::dist::Communicator& comm = miso::dist::Communicator::world();
        return miso::dist::run_ranked(comm, [&] {
          miso::EvalOptions o;
          o.task = f->task;
          o.plant = f->plant;
          o.setting = miso::parse_setting(f->setting);
          o.mode = miso::parse_mode(f->mode);
          o.methods = split(f->methods);
          o.models_dir = f->models.empty() ? ::miso::tools::bundled_models_dir() : f->models;
          o.episodes = f->episodes;
          o.first_seed = f->first_seed;
          o.steps = f->steps.value_or(0);                   // EvalOptions: 0 is the task's
          o.perturb_sigma = f->sigma;
          o.violation_beta = f->violation_beta.value_or(-1);  // EvalOptions: < 0 is the task's
          o.seed = f->solver.seed;
          o.online = miso::tools::make_solver_options(f->solver, f->task);
          o.backend = miso::tools::checked_backend(f->backend);
          auto oracle_flags = f->solver;
          oracle_flags.preset = "oracle";
          oracle_flags.iters = oracle_flags.linesearch = oracle_flags.samples = std::nullopt;
          o.oracle = miso::tools::make_solver_options(oracle_flags, f->task);
          std::vector<int> ks = f->k_sweep.empty() ? std::vector<int>{f->K} : f->k_sweep;
          nlohmann::json all = nlohmann::json::array();
          std::vector<miso::EvalReport> reports;
          // --episode-block: consecutive blocks of the episodes (eval_block's alignment), merged as ranks' are.
          auto evaluate = [&](const miso::EvalOptions& whole) {
            if (f->episode_block <= 0 || f->episode_block >= whole.episodes) return miso::dist::run_eval_sharded(whole, comm);
            const int blocks = (whole.episodes + f->episode_block - 1) / f->episode_block;
            std::vector<miso::EvalReport> parts;
            for (int b = 0; b < blocks; ++b) {
              const miso::EvalOptions part = miso::dist::eval_block(whole, b, blocks);
              if (part.episodes == 0) continue;
              if (comm.root() && whole.progress)
                std::fprintf(stderr, "eval: episode block %d of %d (%d episodes from seed %llu)\n", b + 1, blocks, part.episodes,
                             static_cast<unsigned long long>(part.first_seed));
              parts.push_back(miso::dist::run_eval_sharded(part, comm));
            }
            if (!comm.root()) return parts.back();  // only rank 0 holds the merged blocks and writes them
            return miso::dist::merge_eval_reports(whole, parts);
          };
          for (int K : ks) {
            o.K = K;
            reports.push_back(evaluate(o));
            if (comm.root()) miso::tools::print_eval_table(reports.back(), stdout);
            all.push_back(reports.back().to_json());
          }
          if (!comm.root()) return 0;  // rank 0 holds the merged reports and writes them
          if (!f->json.empty()) miso::write_json_file(f->json, ks.size() == 1 ? all[0] : nlohmann::json{{"sweep", all}});
          if (!f->svg.empty()) {
            if (ks.size() == 1) {
              miso::tools::write_argmin_heatmap(reports[0], f->svg);
            } else {
              miso::plot::LineChart c;
              c.title = f->task + " (" + f->setting + ", " + f->mode + "): mean cost vs K";
              c.xlabel = "K (number of initial solutions)";
              c.ylabel = "mean cost J (+- SE)";
              c.log_x = true;
              for (size_t m = 0; m < o.methods.size(); ++m) {
                miso::plot::Series s;
                s.name = o.methods[m];
                for (size_t i = 0; i < ks.size(); ++i) {
                  s.x.push_back(ks[i]);
                  s.y.push_back(reports[i].rows[m].mean);
                  s.err.push_back(reports[i].rows[m].se);
                }
                c.series.push_back(s);
              }
              miso::plot::write_chart(f->svg, c);
              std::string heat = f->svg;
              heat.insert(heat.size() - 4, "-argmin");
              miso::tools::write_argmin_heatmap(reports.back(), heat);
            }
            std::cout << "pictures: " << f->svg << "\n";
          }
          return 0;
        });
      };
    });

}  // namespace
