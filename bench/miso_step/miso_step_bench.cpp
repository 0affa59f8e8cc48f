// BM_cpu_miso_step_<task>: one online MISO step through the public API, as `miso eval` runs it:
// Planner::plan (miso/planner.hpp) with initializer miso-wta: predict_candidates (features,
// Transformer, de-standardization) -> miso::solve in multiple mode with the task's paper optimizer at
// the online budget -> Λ (the task's, argmin J). Problems are sampled and the warm start (zero, an
// episode's first step) is built before the loop; plan() allocates its outputs, as it does for a user.
// Models: the bundled miso-wta (K = 32, trained) where K = 32; other K use random weights of the
// same architecture with the bundled model's scalers (the label says which), written once to a
// temporary models directory; BM_cpu_miso_step_paper_arch_* use the paper's architecture (random weights). Timing depends on the weights only through box-DDP's early stop, so
// the random-weight points are indicative.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <sys/stat.h>

#include "miso/evaluate.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/planner.hpp"
#include "miso/sampling.hpp"
#include "miso/tasks.hpp"
#include "miso/warm_start.hpp"

namespace {

using namespace miso;

// The models directory for (task, K): the bundled one where its miso-wta has K candidates, else a
// temporary one holding a random-weight miso-wta-K<K> with the bundled scalers.
// paper_arch: the paper's architecture (default_config: 4 blocks of width 64) with random weights
// instead, at every K (the bundled models are smaller until issue #13's paper-size ones replace them).
std::string models_dir_for(const std::string& task, int K, bool& trained, bool paper_arch = false) {
  const std::string bundled_dir = MISO_BUNDLED_MODELS_DIR;
  nn::Model bundled = nn::load_model(bundled_dir + "/" + task + "/miso-wta.safetensors");
  trained = bundled.candidates() == K && !paper_arch;
  if (trained) return bundled_dir;
  const char* tmp = std::getenv("TMPDIR");
  const std::string dir = std::string(tmp && *tmp ? tmp : "/tmp") + (paper_arch ? "/miso_step_bench_paper_models" : "/miso_step_bench_models");
  ::mkdir(dir.c_str(), 0755);
  ::mkdir((dir + "/" + task).c_str(), 0755);
  nn::TransformerConfig c = paper_arch ? nn::default_config(task, K) : bundled.config;
  c.K = K;
  nn::Model m = nn::make_model(task, c, nn::ModelKind::Transformer, 1, 0);
  m.scalers = bundled.scalers;
  nn::save_model(dir + "/" + task + "/miso-wta-K" + std::to_string(K) + ".safetensors", m);
  return dir;
}

void miso_step(benchmark::State& st, const std::string& task, bool paper_arch = false) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  bool trained = false;
  PlannerOptions o = default_planner_options(task);
  o.initializer = "miso-wta";
  o.K = K;
  o.models_dir = models_dir_for(task, K, trained, paper_arch);
  o.mode = Mode::Multiple;
  const Planner planner(o);
  const auto sh = task_shape(task);
  const ProblemBatch<float> pb = sample_problems<float>(task, B, 777);
  std::vector<float> ws_u(static_cast<size_t>(B) * sh.horizon * sh.nu), ws_x(static_cast<size_t>(B) * (sh.horizon + 1) * sh.nx);
  for (int b = 0; b < B; ++b)
    zero_warm_start<float>(task, ws_u.data() + static_cast<size_t>(b) * sh.horizon * sh.nu,
                           ws_x.data() + static_cast<size_t>(b) * (sh.horizon + 1) * sh.nx);
  double selected_cost = 0;
  for (auto _ : st) {
    const auto r = planner.plan(pb, ws_u.data(), ws_x.data());
    benchmark::DoNotOptimize(r.selected.data());
    for (int b = 0; b < B; ++b) selected_cost += r.selected_cost(b);
  }
  st.SetItemsProcessed(st.iterations() * B);  // problems (MISO steps) per second
  st.counters["candidate-solves/s"] = benchmark::Counter(double(st.iterations()) * B * K, benchmark::Counter::kIsRate);
  st.counters["mean_J"] = selected_cost / (double(st.iterations()) * B);
  st.SetLabel(trained ? "trained miso-wta" : paper_arch ? "paper-size architecture, random weights" : "random weights");
}

// The same step without the planner: predict_candidates and solve called directly (what this benchmark
// did before the planner existed), to show what the object costs beside the work it does.
void miso_step_direct(benchmark::State& st, const std::string& task) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  bool trained = false;
  const nn::Model model = nn::load_model(model_path(models_dir_for(task, K, trained), task, "miso-wta", K));
  const auto sh = task_shape(task);
  const ProblemBatch<float> pb = sample_problems<float>(task, B, 777);
  std::vector<float> ws_u(static_cast<size_t>(B) * sh.horizon * sh.nu), ws_x(static_cast<size_t>(B) * (sh.horizon + 1) * sh.nx);
  for (int b = 0; b < B; ++b)
    zero_warm_start<float>(task, ws_u.data() + static_cast<size_t>(b) * sh.horizon * sh.nu,
                           ws_x.data() + static_cast<size_t>(b) * (sh.horizon + 1) * sh.nx);
  const SolverOptions options = online_preset(task, default_optimizer(task));
  double selected_cost = 0;
  for (auto _ : st) {
    const auto cand = nn::predict_candidates(model, pb.x0.data(), pb.reference.data(), ws_u.data(), ws_x.data(), B);
    const auto r = solve<float>(pb, cand.data(), K, options, Mode::Multiple);
    benchmark::DoNotOptimize(r.selected.data());
    for (int b = 0; b < B; ++b) selected_cost += r.selected_cost(b);
  }
  st.SetItemsProcessed(st.iterations() * B);
  st.counters["mean_J"] = selected_cost / (double(st.iterations()) * B);
  st.SetLabel(trained ? "trained miso-wta, no planner" : "random weights, no planner");
}

void BM_cpu_miso_step_cartpole(benchmark::State& st) { miso_step(st, "cartpole"); }
void BM_cpu_miso_step_direct_cartpole(benchmark::State& st) { miso_step_direct(st, "cartpole"); }
void BM_cpu_miso_step_direct_driving(benchmark::State& st) { miso_step_direct(st, "driving"); }
void BM_cpu_miso_step_reacher(benchmark::State& st) { miso_step(st, "reacher"); }
void BM_cpu_miso_step_driving(benchmark::State& st) { miso_step(st, "driving"); }
void BM_cpu_miso_step_paper_arch_driving(benchmark::State& st) { miso_step(st, "driving", true); }
void BM_cpu_miso_step_paper_arch_cartpole(benchmark::State& st) { miso_step(st, "cartpole", true); }

#define MISO_STEP_GRID \
  ->ArgsProduct({{1, 64, 1024}, {1, 8, 32, 128}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_cpu_miso_step_cartpole) MISO_STEP_GRID;
BENCHMARK(BM_cpu_miso_step_reacher) MISO_STEP_GRID;
BENCHMARK(BM_cpu_miso_step_driving) MISO_STEP_GRID;
BENCHMARK(BM_cpu_miso_step_paper_arch_driving)->ArgsProduct({{1, 64}, {32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_cpu_miso_step_paper_arch_cartpole)->ArgsProduct({{1, 64}, {32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_cpu_miso_step_direct_cartpole)->ArgsProduct({{1, 64}, {32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_cpu_miso_step_direct_driving)->ArgsProduct({{1, 64}, {32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
#undef MISO_STEP_GRID

}  // namespace
