// BM_cpu_miso_step_<task>: one online MISO step through the public API, as `miso eval` runs it:
// predict_candidates (features, Transformer, de-standardization) -> miso::solve in multiple mode with
// the task's paper optimizer at the online budget -> Λ = argmin J. Problems are sampled and the warm
// start (zero, an episode's first step) is built before the loop; predict_candidates and solve
// allocate their outputs, as they do for a user.
// Models: the bundled miso-wta (K = 32, trained) where K = 32; other K use random weights of the
// same architecture with the bundled model's scalers (the label says which). Timing depends on the
// weights only through box-DDP's early stop, so the random-weight points are indicative.
#include <benchmark/benchmark.h>

#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/options.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"
#include "miso/warm_start.hpp"

namespace {

using namespace miso;

nn::Model model_for(const std::string& task, int K, bool& trained) {
  nn::Model bundled = nn::load_model(std::string(MISO_BUNDLED_MODELS_DIR) + "/" + task + "/miso-wta.safetensors");
  trained = bundled.candidates() == K;
  if (trained) return bundled;
  nn::TransformerConfig c = bundled.config;
  c.K = K;
  nn::Model m = nn::make_model(task, c, nn::ModelKind::Transformer, 1, 0);
  m.scalers = bundled.scalers;
  return m;
}

void miso_step(benchmark::State& st, const std::string& task) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  bool trained = false;
  const nn::Model model = model_for(task, K, trained);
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
  st.SetItemsProcessed(st.iterations() * B);  // problems (MISO steps) per second
  st.counters["candidate-solves/s"] = benchmark::Counter(double(st.iterations()) * B * K, benchmark::Counter::kIsRate);
  st.counters["mean_J"] = selected_cost / (double(st.iterations()) * B);
  st.SetLabel(trained ? "trained miso-wta" : "random weights");
}

void BM_cpu_miso_step_cartpole(benchmark::State& st) { miso_step(st, "cartpole"); }
void BM_cpu_miso_step_reacher(benchmark::State& st) { miso_step(st, "reacher"); }
void BM_cpu_miso_step_driving(benchmark::State& st) { miso_step(st, "driving"); }

#define MISO_STEP_GRID \
  ->ArgsProduct({{1, 64, 1024}, {1, 8, 32, 128}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_cpu_miso_step_cartpole) MISO_STEP_GRID;
BENCHMARK(BM_cpu_miso_step_reacher) MISO_STEP_GRID;
BENCHMARK(BM_cpu_miso_step_driving) MISO_STEP_GRID;
#undef MISO_STEP_GRID

}  // namespace
