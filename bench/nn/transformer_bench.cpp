// Transformer on the CPU, driving configuration (reference.md §1: 4 layers, 64 wide, 40 tokens):
// inference of one multi-output model with K outputs against an ensemble of K single-output models,
// K in {1..128}, B in {1, 64, 1024}; and training steps (forward + losses + backward + AdamW).
// Both inference paths run exactly what model_forward runs (the ensemble one member per OpenMP
// thread, the multi-output model on one thread), but with activations allocated before the loop.
// FLOPS counts multiply-adds of the linear layers and attention as 2 flops (LayerNorm, softmax,
// GELU not counted), so it is a lower bound on the work done.
#include <benchmark/benchmark.h>

#include <omp.h>

#include <random>

#include "host/nn/adamw.hpp"
#include "host/nn/cpu_kernels.hpp"
#include "miso/nn/losses.hpp"
#include "host/nn/transformer.hpp"
#include "miso/nn/model.hpp"

namespace {

using namespace miso::nn;

std::vector<float> random_input(const TransformerConfig& c, int B) {
  std::mt19937 rng(1);
  std::normal_distribution<float> n(0, 1);
  std::vector<float> v(static_cast<size_t>(B) * c.src_len * c.src_dim);
  for (auto& x : v) x = n(rng);
  return v;
}

// Flops of one sample's forward pass (see the file comment for what is counted).
double forward_flops(const TransformerConfig& c) {
  const double T = c.src_len, C = c.n_embd;
  const double per_layer = T * (2 * 3 * C * C + 2 * C * C + 2 * 8 * C * C) + 2 * 2 * T * T * C;
  return c.n_layer * per_layer + T * 2 * C * (c.src_dim + c.K * c.out_dim);
}

void set_counters(benchmark::State& st, int B, int K, double flops_per_sample) {
  st.SetItemsProcessed(st.iterations() * B);  // samples (problems) per second
  st.counters["candidates/s"] = benchmark::Counter(double(st.iterations()) * B * K, benchmark::Counter::kIsRate);
  st.counters["FLOPS"] = benchmark::Counter(double(st.iterations()) * B * flops_per_sample, benchmark::Counter::kIsRate);
}

// packed: the Linear weights packed once before the loop (pack_linears), as a planner's model does;
// otherwise every call repacks them (model_forward without a PackedModel).
void forward_multi(benchmark::State& st, bool packed) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const Model m = make_model("driving", default_config("driving", K), ModelKind::Transformer, 1, 0);
  const auto src = random_input(m.config, B);
  std::vector<float> out(static_cast<size_t>(B) * m.config.src_len * K * m.config.out_dim);
  TransformerContext<float> ctx;
  const PackedLinears<float> linears = pack_linears(m.config, m.members[0].data());
  const PackedLinears<float>* p = packed ? &linears : nullptr;
  transformer_forward(m.config, m.members[0].data(), src.data(), B, out.data(), ctx, nullptr, p);  // sizes ctx
  for (auto _ : st) {
    transformer_forward(m.config, m.members[0].data(), src.data(), B, out.data(), ctx, nullptr, p);
    benchmark::DoNotOptimize(out.data());
  }
  set_counters(st, B, K, forward_flops(m.config));
  if (packed) st.SetLabel("weights packed once");
}
void BM_cpu_forward_multi(benchmark::State& st) { forward_multi(st, false); }
void BM_cpu_forward_multi_packed(benchmark::State& st) { forward_multi(st, true); }

// The same forward on each CPU kernel set (host/nn/cpu_kernels.hpp), side by side in one run: the
// set is switched for the benchmark and put back after it.
void forward_on(benchmark::State& st, CpuKernels k) {
  if (k == CpuKernels::Avx2Fma && !cpu_has_avx2_fma()) {
    st.SkipWithError("this CPU lacks AVX2 or FMA");
    return;
  }
  const CpuKernels before = cpu_kernels();
  set_cpu_kernels(k);
  BM_cpu_forward_multi(st);
  set_cpu_kernels(before);
  st.SetLabel(cpu_kernels_name(k));
}
void BM_cpu_forward_kernels_generic(benchmark::State& st) { forward_on(st, CpuKernels::Generic); }
void BM_cpu_forward_kernels_avx2(benchmark::State& st) { forward_on(st, CpuKernels::Avx2Fma); }

void BM_cpu_forward_ensemble(benchmark::State& st) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const Model m = make_model("driving", default_config("driving", 1), ModelKind::Ensemble, K, 0);
  const auto src = random_input(m.config, B);
  const size_t part = static_cast<size_t>(B) * m.config.src_len * m.config.out_dim;
  std::vector<float> out(part * K);  // member-major here; model_forward's interleave is a copy, not timed
  // One activation context per thread, reused by its members: one per member would hold K copies of
  // the B=1024 activations (about 0.7 GB each) and run out of memory at K = 32.
  std::vector<TransformerContext<float>> ctx(static_cast<size_t>(omp_get_max_threads()));
  auto forward_all = [&] {
#pragma omp parallel for schedule(static) if (K > 1)
    for (int k = 0; k < K; ++k)
      transformer_forward(m.config, m.members[k].data(), src.data(), B, out.data() + k * part, ctx[omp_get_thread_num()]);
  };
  forward_all();  // sizes the contexts before the timed loop
  for (auto _ : st) {
    forward_all();
    benchmark::DoNotOptimize(out.data());
  }
  set_counters(st, B, K, K * forward_flops(m.config));
}

// The full K x B grid for both (none left out); the ensemble at B=1024, K=128 takes about a minute
// per call on this machine, so MinTime is short and the big points run one iteration each.
#define MISO_FORWARD_GRID                                                                                  \
  ->ArgsProduct({{1, 64, 1024}, {1, 2, 4, 8, 16, 32, 64, 128}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1) \
      ->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_cpu_forward_multi) MISO_FORWARD_GRID;
BENCHMARK(BM_cpu_forward_ensemble) MISO_FORWARD_GRID;
BENCHMARK(BM_cpu_forward_multi_packed)->ArgsProduct({{1, 64, 1024}, {32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_cpu_forward_kernels_generic)->ArgsProduct({{1, 64}, {32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_cpu_forward_kernels_avx2)->ArgsProduct({{1, 64}, {32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
#undef MISO_FORWARD_GRID

// One optimizer step on a batch (mix loss with the state loss): items = samples.
template <int NX, int NU, int H>
void train_step(benchmark::State& st, const std::string& task, double lr) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const TransformerConfig c = default_config(task, K);
  Model m = make_model(task, c, ModelKind::Transformer, 1, 0);
  const auto src = random_input(c, B);
  std::vector<float> y(static_cast<size_t>(B) * c.src_len * K * c.out_dim), du(y.size()), grads(m.members[0].size());
  std::vector<float> us(static_cast<size_t>(B) * H * NU, 0.1f), xs(static_cast<size_t>(B) * (H + 1) * NX, 0.f);
  const LossWeights w = default_loss_weights(task, LossKind::Mix);
  const auto specs = param_layout(c);
  AdamWState adam = make_adamw_state(static_cast<int64_t>(grads.size()));
  TransformerContext<float> ctx;
  uint32_t step = 0;
  for (auto _ : st) {
    const DropoutRng d{0, step++};
    transformer_forward(c, m.members[0].data(), src.data(), B, y.data(), ctx, &d);
    miso_loss<float>(task, LossKind::Mix, w, y.data(), us.data(), xs.data(), B, K, du.data());
    transformer_backward(c, m.members[0].data(), ctx, du.data(), grads.data(), GradientMode::Overwrite);
    clip_grad_norm(grads.data(), static_cast<int64_t>(grads.size()), 2.0);
    adamw_step({lr, 0.9, 0.999, 1e-8, 1e-4}, adam, m.members[0].data(), grads.data(), specs);
  }
  st.SetItemsProcessed(st.iterations() * B);
  st.counters["params"] = double(grads.size());
}

void BM_cpu_train_step_driving(benchmark::State& st) { train_step<5, 2, 40>(st, "driving", 1e-4); }
void BM_cpu_train_step_cartpole(benchmark::State& st) { train_step<4, 1, 9>(st, "cartpole", 3e-4); }
BENCHMARK(BM_cpu_train_step_driving)->ArgsProduct({{64, 256}, {1, 32, 128}})->ArgNames({"B", "K"})->UseRealTime()
    ->MinTime(0.2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cpu_train_step_cartpole)->ArgsProduct({{256}, {1, 32}})->ArgNames({"B", "K"})->UseRealTime()->MinTime(0.2)
    ->Unit(benchmark::kMillisecond);

}  // namespace
