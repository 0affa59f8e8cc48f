// `miso demo`: the README's main job. Warm start vs MISO on the driving task with the bundled
// models: the one-off table, and a picture of a scene right after an abrupt reference change.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <sys/stat.h>

#include "bundled_models.hpp"
#include "command_registry.hpp"
#include "eval_table.hpp"
#include "miso/error.hpp"
#include "miso/evaluate.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/problem_file.hpp"
#include "miso/sampling.hpp"
#include "miso/sequential.hpp"
#include "miso/solve.hpp"
#include "miso/warm_start.hpp"
#include "backend_cli.hpp"
#include "miso/planner.hpp"
#include "plot/svg.hpp"


namespace {

struct DemoFlags {
  std::string models, out_dir = "miso_demo";
  std::string backend = "cpu";
  int episodes = 4, K = 32;
};

// The instance of a warm-start episode where the warm start's cost jumps most: an abrupt event.
struct Scene {
  std::vector<float> x0, ref, ws_u, ws_x;
  std::uint32_t id = 0;
};

Scene find_abrupt_scene(std::uint64_t seed, const miso::PlannerOptions& warm_start) {
  miso::SequentialOptions so;
  so.task = "driving";
  so.episodes = 1;
  so.first_seed = seed;
  so.planner = warm_start;
  Scene best;
  double best_jump = -1, prev = 0;
  so.on_step = [&](const miso::StepInput& s, const miso::SolveResult<float>& r) {
    const double c = r.selected_cost(0), jump = s.step > 0 ? c - prev : 0;
    prev = c;
    if (jump > best_jump) {
      best_jump = jump;
      best.x0.assign(s.x0, s.x0 + 5);
      best.ref.assign(s.reference, s.reference + 41 * 5);
      best.ws_u.assign(s.ws_controls, s.ws_controls + 80);
      best.ws_x.assign(s.ws_states, s.ws_states + 41 * 5);
      best.id = miso::step_stream_id(seed, s.step);
    }
  };
  miso::run_sequential(so);
  return best;
}

miso::plot::Series path(const std::string& name, const float* states /*(41,5)*/, const std::string& color, bool dashed,
                        bool markers = false) {
  miso::plot::Series s;
  s.name = name;
  for (int t = 0; t <= 40; ++t) {
    s.x.push_back(states[t * 5 + 0]);
    s.y.push_back(states[t * 5 + 1]);
  }
  s.color = color;
  s.dashed = dashed;
  s.markers = markers;
  return s;
}

void scene_picture(const miso::PlannerOptions& base, const std::string& svg) {
  miso::PlannerOptions ws = base;  // the warm-start closed loop the scene is found in
  ws.initializer = "warm-start";
  ws.mode = miso::Mode::Single;
  const Scene sc = find_abrupt_scene(1000000, ws);
  miso::PlannerOptions star = base;
  star.initializer = "miso-wta-star";
  const miso::Planner planner(star);
  miso::ProblemBatch<float> pb;
  pb.task = "driving";
  pb.B = 1;
  pb.x0 = sc.x0;
  pb.reference = sc.ref;
  pb.ids = {sc.id};
  const int k = planner.candidates_per_problem() - 1;  // candidate 0 is the warm start
  const auto r = planner.plan(pb, sc.ws_u.data(), sc.ws_x.data());
  miso::plot::LineChart c;
  c.title = "driving: after an abrupt reference change (MISO* = warm start + " + std::to_string(k) + " predictions)";
  c.xlabel = "x (m)";
  c.ylabel = "y (m)";
  c.equal_aspect = true;
  for (int i = 1; i <= k; ++i) {
    auto s = path(i == 1 ? "MISO candidates" : "", r.states.data() + i * 41 * 5, "#c7d7ee", false);
    if (i > 1) s.name.clear();
    c.series.push_back(s);
  }
  c.series.push_back(path("warm start (refined)", r.states.data(), "#d62728", false));
  c.series.push_back(path("MISO* selected", r.selected_states(0), "#1f77b4", false, true));
  c.series.push_back(path("reference", sc.ref.data(), "#000000", true));  // on top: it is what both track
  miso::plot::write_chart(svg, c);
  std::printf("scene: warm start J = %.4g, MISO* J = %.4g (candidate %d selected)\n", double(r.cost[0]),
              double(r.selected_cost(0)), r.selected[0]);
}

// Cart-pole: the pole angle of each refined MISO candidate over the horizon, for one test instance.
void cartpole_picture(const std::string& models, int K, miso::Backend backend, const std::string& svg) {
  auto pb = miso::sample_problems<float>("cartpole", 1, 1000000);
  const std::vector<float> ws_u(9, 0.f), ws_x(40, 0.f);  // the first step of an episode
  miso::PlannerOptions o = miso::default_planner_options("cartpole");  // box-DDP, online budget
  o.initializer = "miso-wta-star";
  o.K = K;
  o.models_dir = models;
  o.mode = miso::Mode::Multiple;
  o.backend = backend;
  const miso::Planner planner(o);
  const int k = planner.candidates_per_problem() - 1;  // candidate 0 is the warm start
  const auto r = planner.plan(pb, ws_u.data(), ws_x.data());
  miso::plot::LineChart c;
  c.title = "cart-pole: pole angle of the refined candidates (MISO*, box-DDP)";
  c.xlabel = "step (0.2 s)";
  c.ylabel = "theta (rad, wrapped to [-pi, pi)), 0 = upright";
  auto theta = [&](int i, const std::string& name, const std::string& color, bool dashed) {
    miso::plot::Series s;
    s.name = name;
    for (int t = 0; t <= 9; ++t) { s.x.push_back(t); s.y.push_back(r.states[(static_cast<size_t>(i) * 10 + t) * 4 + 2]); }
    s.color = color;
    s.dashed = dashed;
    s.markers = false;
    return s;
  };
  for (int i = 1; i <= k; ++i) c.series.push_back(theta(i, i == 1 ? "MISO candidates" : "", "#c7d7ee", false));
  c.series.push_back(theta(0, "warm start (zeros, refined)", "#d62728", true));
  c.series.push_back(theta(r.selected[0], "selected", "#1f77b4", false));
  miso::plot::write_chart(svg, c);
}

MISO_COMMAND("demo",
             "The main job on the bundled models: warm start vs MISO on the driving task (one-off, iLQR), the "
             "table on stdout and pictures in --out-dir.",
             [](CLI::App& sub) {
               auto f = std::make_shared<DemoFlags>();
               sub.add_option("--models", f->models, "model directory (default: the bundled models)");
               sub.add_option("--out-dir", f->out_dir, "where the pictures go")->capture_default_str();
               sub.add_option("--episodes", f->episodes, "test episodes (150 steps each)")->capture_default_str();
               sub.add_option("--K", f->K, "candidates")->capture_default_str();
               miso::tools::add_backend_flag(sub, f->backend);
               return [f]() {
                 MISO_CHECK(f->episodes >= 1, "--episodes must be >= 1 (got ", f->episodes, ")");
                 MISO_CHECK(f->K >= 1, "--K must be >= 1 (got ", f->K, ")");
                 const std::string models = f->models.empty() ? ::miso::tools::bundled_models_dir() : f->models;
                 const miso::Backend backend = miso::tools::checked_backend(f->backend);
                 ::mkdir(f->out_dir.c_str(), 0755);
                 miso::EvalOptions o;
                 o.task = "driving";
                 o.setting = miso::Setting::OneOff;
                 o.mode = miso::Mode::Multiple;
                 o.methods = {"warm-start", "warm-start-perturb", "miso-wta", "miso-wta-star"};
                 o.K = f->K;
                 o.models_dir = models;
                 o.episodes = f->episodes;
                 o.online = miso::online_preset("driving", miso::Optimizer::Ilqr);
                 o.oracle = miso::oracle_preset("driving", miso::Optimizer::Ilqr);
                 o.backend = backend;
                 o.progress = false;
                 const auto rep = miso::run_eval(o);
                 miso::tools::print_eval_table(rep, stdout);
                 miso::write_json_file(f->out_dir + "/driving_one_off.json", rep.to_json());
                 const std::string scene = f->out_dir + "/driving_scene.svg";
                 miso::PlannerOptions base = miso::default_planner_options("driving");  // iLQR, the table's budgets
                 base.K = f->K;
                 base.models_dir = models;
                 base.mode = miso::Mode::Multiple;
                 base.backend = backend;
                 scene_picture(base, scene);
                 const std::string cart = f->out_dir + "/cartpole_candidates.svg";
                 cartpole_picture(models, f->K, backend, cart);
                 std::printf("pictures: %s, %s (CSV beside each); table: %s/driving_one_off.json\n", scene.c_str(),
                             cart.c_str(), f->out_dir.c_str());
                 return 0;
               };
             });

}  // namespace
