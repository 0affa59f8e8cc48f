// Transformer on the CPU: forward latency at B = 1 for the driving configuration (reference.md §1)
// with K in {1, 8, 32, 128} and an ensemble of 32 single-output models, and training throughput
// (forward + losses + backward + AdamW per sample) at the default CPU batch sizes.
#include <benchmark/benchmark.h>

#include <random>

#include "host/nn/adamw.hpp"
#include "host/nn/losses.hpp"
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

void BM_host_transformer_forward(benchmark::State& st) {
  const int K = static_cast<int>(st.range(0)), B = static_cast<int>(st.range(1));
  const Model m = make_model("driving", default_config("driving", K), ModelKind::Transformer, 1, 0);
  const auto src = random_input(m.config, B);
  std::vector<float> out(static_cast<size_t>(B) * m.config.src_len * K * m.config.out_dim);
  TransformerContext<float> ctx;
  for (auto _ : st) {
    transformer_forward(m.config, m.members[0].data(), src.data(), B, out.data(), ctx);
    benchmark::DoNotOptimize(out.data());
  }
  st.SetItemsProcessed(st.iterations() * B);
}
BENCHMARK(BM_host_transformer_forward)->ArgsProduct({{1, 8, 32, 128}, {1}})->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_host_ensemble_forward(benchmark::State& st) {
  const int M = static_cast<int>(st.range(0)), B = static_cast<int>(st.range(1));
  const Model m = make_model("driving", default_config("driving", 1), ModelKind::Ensemble, M, 0);
  const auto src = random_input(m.config, B);
  std::vector<float> out(static_cast<size_t>(B) * m.config.src_len * M * m.config.out_dim);
  for (auto _ : st) {
    model_forward(m, src.data(), B, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  st.SetItemsProcessed(st.iterations() * B);
}
BENCHMARK(BM_host_ensemble_forward)->Args({32, 1})->UseRealTime()->Unit(benchmark::kMicrosecond);

// One optimizer step on a batch (driving, K = 32, mix loss with the state loss): items = samples.
void BM_host_transformer_train_step(benchmark::State& st) {
  const int K = static_cast<int>(st.range(0)), B = static_cast<int>(st.range(1));
  const TransformerConfig c = default_config("driving", K);
  Model m = make_model("driving", c, ModelKind::Transformer, 1, 0);
  const auto src = random_input(c, B);
  std::vector<float> y(static_cast<size_t>(B) * c.src_len * K * 2), du(y.size()), grads(m.members[0].size());
  std::vector<float> us(static_cast<size_t>(B) * 40 * 2, 0.1f), xs(static_cast<size_t>(B) * 41 * 5, 0.f);
  for (int b = 0; b < B; ++b) xs[static_cast<size_t>(b) * 41 * 5 + 3] = 5.f;
  const LossWeights w = default_loss_weights("driving", LossKind::Mix);
  const auto specs = param_layout(c);
  AdamWState adam = make_adamw_state(static_cast<int64_t>(grads.size()));
  TransformerContext<float> ctx;
  uint32_t step = 0;
  for (auto _ : st) {
    const DropoutRng d{0, step++};
    transformer_forward(c, m.members[0].data(), src.data(), B, y.data(), ctx, &d);
    miso_loss<float>("driving", LossKind::Mix, w, y.data(), us.data(), xs.data(), B, K, du.data());
    transformer_backward(c, m.members[0].data(), ctx, du.data(), grads.data(), GradientMode::Overwrite);
    clip_grad_norm(grads.data(), static_cast<int64_t>(grads.size()), 2.0);
    adamw_step({1e-4, 0.9, 0.999, 1e-8, 1e-4}, adam, m.members[0].data(), grads.data(), specs);
  }
  st.SetItemsProcessed(st.iterations() * B);
}
BENCHMARK(BM_host_transformer_train_step)->Args({32, 64})->Args({32, 256})->UseRealTime()->Unit(benchmark::kMillisecond);

// Cart-pole (the 2-core CI training target): K = 32, batch 256.
void BM_host_transformer_train_step_cartpole(benchmark::State& st) {
  const int K = static_cast<int>(st.range(0)), B = static_cast<int>(st.range(1));
  const TransformerConfig c = default_config("cartpole", K);
  Model m = make_model("cartpole", c, ModelKind::Transformer, 1, 0);
  const auto src = random_input(c, B);
  std::vector<float> y(static_cast<size_t>(B) * c.src_len * K), du(y.size()), grads(m.members[0].size());
  std::vector<float> us(static_cast<size_t>(B) * 9, 0.1f), xs(static_cast<size_t>(B) * 10 * 4, 0.f);
  const LossWeights w = default_loss_weights("cartpole", LossKind::Mix);
  const auto specs = param_layout(c);
  AdamWState adam = make_adamw_state(static_cast<int64_t>(grads.size()));
  TransformerContext<float> ctx;
  uint32_t step = 0;
  for (auto _ : st) {
    const DropoutRng d{0, step++};
    transformer_forward(c, m.members[0].data(), src.data(), B, y.data(), ctx, &d);
    miso_loss<float>("cartpole", LossKind::Mix, w, y.data(), us.data(), xs.data(), B, K, du.data());
    transformer_backward(c, m.members[0].data(), ctx, du.data(), grads.data(), GradientMode::Overwrite);
    clip_grad_norm(grads.data(), static_cast<int64_t>(grads.size()), 2.0);
    adamw_step({3e-4, 0.9, 0.999, 1e-8, 1e-4}, adam, m.members[0].data(), grads.data(), specs);
  }
  st.SetItemsProcessed(st.iterations() * B);
}
BENCHMARK(BM_host_transformer_train_step_cartpole)->Args({32, 256})->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
