// `miso rollout`: sequential (closed-loop) episodes with the warm start, mean +- SE of the per-step J.
#include <cstdio>
#include <iostream>
#include <optional>

#include "command_registry.hpp"
#include "miso/error.hpp"
#include "miso/problem_file.hpp"
#include "miso/sequential.hpp"
#include "backend_cli.hpp"
#include "solver_cli.hpp"

namespace {

struct RolloutFlags {
  std::string task, json;
  std::string plant;  // --plant: empty is the task's own
  std::string backend = "cpu";
  int episodes = 100;
  std::optional<int> steps;  // unset: the task's episode length
  unsigned long long first_seed = 0;
  miso::tools::SolverFlags solver;
};

MISO_COMMAND("rollout",
             "Closed-loop episodes initialized by the warm start (the previous solution shifted one step): prints "
             "mean +- standard error over episodes of the per-episode mean objective J.",
             [](CLI::App& sub) {
               auto f = std::make_shared<RolloutFlags>();
               sub.add_option("--task", f->task, ::miso::tools::task_option_help())->required();
               sub.add_option("--episodes", f->episodes, "number of episodes")->capture_default_str();
               sub.add_option("--seed,--episode-seed", f->first_seed, "seed of the first episode (episode e: seed + e)")->capture_default_str();
               sub.add_option("--steps", f->steps, "steps per episode (default: the task's episode length)");
               sub.add_option("--json", f->json, "write per-episode results here");
               sub.add_option("--plant", f->plant, "the closed loop's plant: model (the task's own, default) or another the task has (reacher: mujoco, MuJoCo itself, where miso is built with it)");
               miso::tools::add_solver_flags(sub, f->solver, "--noise-seed");
               miso::tools::add_backend_flag(sub, f->backend);
               return [f]() {
                 MISO_CHECK(f->episodes >= 1, "--episodes must be >= 1 (got ", f->episodes, ")");
                 MISO_CHECK(!f->steps || *f->steps >= 1, "--steps must be >= 1 (got ", f->steps.value_or(0),
                            "; leave it out for the task's episode length)");
                 miso::SequentialOptions o;
                 o.task = f->task;
                 o.plant = f->plant;
                 o.episodes = f->episodes;
                 o.first_seed = f->first_seed;
                 o.steps = f->steps.value_or(0);  // SequentialOptions: 0 is the task's
                 o.planner = miso::default_planner_options(f->task);  // the warm start alone
                 o.planner.online = miso::tools::make_solver_options(f->solver, f->task);
                 o.planner.backend = miso::tools::checked_backend(f->backend);
                 o.progress = true;
                 const auto s = miso::run_sequential(o);
                 std::printf("%s warm-start sequential (%s, %d episodes): mean cost %.6g +- %.3g (SE)\n", f->task.c_str(),
                             miso::optimizer_name(o.planner.online.optimizer).c_str(), s.n, s.mean, s.se);
                 if (!f->json.empty()) {
                   nlohmann::json eps = nlohmann::json::array();
                   for (const auto& e : s.episodes) eps.push_back({{"seed", e.seed}, {"mean", e.mean}, {"step_costs", e.step_costs}});
                   miso::write_json_file(f->json, {{"task", f->task}, {"method", "warm-start"},
                                                   {"optimizer", miso::optimizer_name(o.planner.online.optimizer)},
                                                   {"mean", s.mean}, {"se", s.se}, {"n", s.n}, {"episodes", eps}});
                 }
                 return 0;
               };
             });

}  // namespace
