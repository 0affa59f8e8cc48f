// GPU training step (cuda/nn/: DeviceTransformer forward with dropout, the task's device loss with the
// state term, backward, clipping, AdamW), the twin of bench/nn/transformer_bench.cpp's
// BM_cpu_train_step_* (same configuration, loss and batch shapes): items = samples, CUDA-event time.
#include <benchmark/benchmark.h>

#include <vector>

#include "fixtures.hpp"
#include "cuda/nn/loss.h"
#include "cuda/nn/train_layers.h"
#include "cuda/nn/transformer_train.h"
#include "host/nn/transformer.hpp"
#include "miso/task_registry.hpp"

namespace miso {
namespace {

void gpu_train_step(benchmark::State& st, const std::string& task, double lr) {
  cuda::train::register_builtin_loss_kernels();
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const nn::TransformerConfig c = nn::default_config(task, K);
  const TaskShape sh = task_shape(task);
  nn::Model m = nn::make_model(task, c, nn::ModelKind::Transformer, 1, 0);
  const int64_t P = nn::param_count(c);
  std::vector<float> src(static_cast<size_t>(B) * c.src_len * c.src_dim, 0.3f);
  std::vector<float> us(static_cast<size_t>(B) * sh.horizon * sh.nu, 0.1f), xs(static_cast<size_t>(B) * (sh.horizon + 1) * sh.nx, 0.f);
  cuda::Stream stream;
  cuda::train::DeviceTransformer<float> net(c, stream.get());
  cuda::DeviceBuffer<float> d_params(P), d_m(P), d_v(P), d_grads(P), d_src(src.size()), d_us(us.size()), d_xs(xs.size());
  cuda::DeviceBuffer<float> d_y(static_cast<size_t>(B) * c.src_len * K * c.out_dim), d_dy(d_y.size());
  cuda::DeviceBuffer<double> d_terms(4), d_norm(1), d_work(static_cast<size_t>(cuda::train::clip_work_doubles(P)));
  d_params.upload(m.members[0].data(), P);
  d_m.fill_bytes(0);
  d_v.fill_bytes(0);
  d_src.upload(src.data(), src.size());
  d_us.upload(us.data(), us.size());
  d_xs.upload(xs.data(), xs.size());
  cuda::train::LossWorkspace ws;
  const nn::LossWeights w = nn::default_loss_weights(task, nn::LossKind::Mix);
  const cuda::train::AdamWParams ap{lr, 0.9, 0.999, 1e-8, 1e-4};
  uint32_t step = 0;
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
  bench::time_on_device(st, [&](cudaStream_t s) {
    net.set_stream(s);
    const nn::DropoutRng d{0, step++};
    net.forward(d_params.data(), d_src.data(), B, d_y.data(), &d);
    cuda::train::miso_loss(task, nn::LossKind::Mix, w, d_y.data(), nullptr, nullptr, d_us.data(), d_xs.data(), B, K, d_dy.data(),
                           1.f, d_terms.data(), ws, s);
    net.backward(d_params.data(), d_dy.data(), d_grads.data(), nn::GradientMode::Overwrite);
    cuda::train::clip_grad_norm(d_grads.data(), P, 2.0, d_norm.data(), d_work.data(), s);
    cuda::train::adamw_step(ap, step, d_params.data(), d_m.data(), d_v.data(), d_grads.data(), nullptr, P, s);
  });
  st.SetItemsProcessed(st.iterations() * B);
  st.counters["params"] = static_cast<double>(P);
}

void BM_cuda_train_step_driving(benchmark::State& st) { gpu_train_step(st, "driving", 1e-4); }
void BM_cuda_train_step_cartpole(benchmark::State& st) { gpu_train_step(st, "cartpole", 3e-4); }
BENCHMARK(BM_cuda_train_step_driving)->ArgsProduct({{64, 256, 1024}, {1, 32, 128}})->ArgNames({"B", "K"})->UseManualTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cuda_train_step_cartpole)->ArgsProduct({{256, 1024}, {1, 32}})->ArgNames({"B", "K"})->UseManualTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace miso
