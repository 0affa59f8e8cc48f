// GPU benchmarks side by side with the CPU ones they replace, in one program so one run on one
// machine gives both (bench/results/cuda_*): BM_<backend>_<op>. GPU times are CUDA-event times of
// device work only (UseManualTime), inputs already on the device; CPU times are wall time of the
// same call with OpenMP. Everything is allocated before the timed loop (bench/cuda/fixtures.hpp).
// Counters: items_per_second = candidate solves (solvers) or candidates produced (forward) per
// second; problems/s; samples/s for MPPI (samples x updates per candidate). main() names the card.
#include <benchmark/benchmark.h>

#include <cuda_runtime_api.h>

#include <string>
#include <vector>

#include "fixtures.hpp"
#include "cuda/device_info.h"
#include "cuda/nn/candidates.h"

namespace {

using namespace miso;
using bench::ForwardFixture;
using bench::SolveFixture;

void solve_counters(benchmark::State& st, const SolveFixture& f) {
  st.SetItemsProcessed(static_cast<int64_t>(st.iterations()) * f.B * f.K);
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * f.B, benchmark::Counter::kIsRate);
  if (f.options.optimizer == Optimizer::Mppi)
    st.counters["samples/s"] = benchmark::Counter(double(st.iterations()) * f.B * f.K * f.options.mppi.samples *
                                                      f.options.mppi.updates, benchmark::Counter::kIsRate);
}

// Args: B, K, iterations (box-DDP / iLQR iterations, MPPI updates). Multiple mode: K optimizer runs
// per problem, then Λ on the device.
void gpu_solve(benchmark::State& st, const std::string& task, Optimizer opt, cuda::SolverImpl impl) {
  SolveFixture f(task, static_cast<int>(st.range(0)), static_cast<int>(st.range(1)), opt, static_cast<int>(st.range(2)));
  bench::time_on_device(st, [&](cudaStream_t s) { cuda::launch_solve<float>(task, f.v, f.dopt, Mode::Multiple, {}, impl, s); });
  solve_counters(st, f);
  st.SetLabel(cuda::solver_impl_name(impl));
}
void cpu_solve(benchmark::State& st, const std::string& task, Optimizer opt) {
  SolveFixture f(task, static_cast<int>(st.range(0)), static_cast<int>(st.range(1)), opt, static_cast<int>(st.range(2)));
  for (auto _ : st) {
    auto r = solve<float>(f.pb, f.cand.data(), f.K, f.options, Mode::Multiple);
    benchmark::DoNotOptimize(r.selected.data());
  }
  solve_counters(st, f);
}

// The paper's pairs, both kernel versions, over B x K x iterations.
#define MISO_SOLVE_BENCH(name, task, opt)                                                                             \
  void BM_cuda_solve_##name##_thread(benchmark::State& st) { gpu_solve(st, task, opt, cuda::SolverImpl::thread_per_candidate); } \
  void BM_cuda_solve_##name##_warp(benchmark::State& st) { gpu_solve(st, task, opt, cuda::SolverImpl::warp_per_candidate); }     \
  void BM_cpu_solve_##name(benchmark::State& st) { cpu_solve(st, task, opt); }
MISO_SOLVE_BENCH(cartpole_boxddp, "cartpole", Optimizer::BoxDdp)
MISO_SOLVE_BENCH(reacher_mppi, "reacher", Optimizer::Mppi)
MISO_SOLVE_BENCH(driving_ilqr, "driving", Optimizer::Ilqr)

#define GPU_GRID ->ArgsProduct({{1, 64, 1024}, {1, 8, 32, 128}, {1, 2, 5, 20}})->ArgNames({"B", "K", "it"}) \
    ->Unit(benchmark::kMicrosecond)->UseManualTime()
// The CPU at B = 1 and 64 (B = 1024 x K = 128 x 20 iterations is minutes of CPU per call).
#define CPU_GRID ->ArgsProduct({{1, 64}, {1, 8, 32, 128}, {1, 2, 5, 20}})->ArgNames({"B", "K", "it"}) \
    ->Unit(benchmark::kMicrosecond)->UseRealTime()
BENCHMARK(BM_cuda_solve_cartpole_boxddp_thread) GPU_GRID;
BENCHMARK(BM_cuda_solve_cartpole_boxddp_warp) GPU_GRID;
BENCHMARK(BM_cpu_solve_cartpole_boxddp) CPU_GRID;
BENCHMARK(BM_cuda_solve_reacher_mppi_thread) GPU_GRID;
BENCHMARK(BM_cuda_solve_reacher_mppi_warp) GPU_GRID;
BENCHMARK(BM_cpu_solve_reacher_mppi) CPU_GRID;
BENCHMARK(BM_cuda_solve_driving_ilqr_thread) GPU_GRID;
BENCHMARK(BM_cuda_solve_driving_ilqr_warp) GPU_GRID;
BENCHMARK(BM_cpu_solve_driving_ilqr) CPU_GRID;

void forward_counters(benchmark::State& st, int B, int K) {
  st.SetItemsProcessed(static_cast<int64_t>(st.iterations()) * B * K);
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
}
// Driving configuration. multi: one network with K outputs; ensemble: K single-output networks.
// Target: multi, B=1, K=32 <= 20 us, flat in K up to 128.
// Layered: the cuBLAS layer-by-layer path (ForwardImpl::layered_cublas) beside the fused kernel.
void gpu_forward(benchmark::State& st, bool ensemble, cuda::ForwardImpl impl = cuda::ForwardImpl::fused_block_per_problem) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  ForwardFixture f("driving", B, ensemble ? 1 : K, ensemble ? K : 1);
  bench::time_on_device(st, [&](cudaStream_t s) { cuda::model_forward(f.dm, f.d_src.data(), B, f.d_out.data(), s, impl); });
  forward_counters(st, B, K);
  st.SetLabel(cuda::forward_impl_name(impl));
}
void cpu_forward(benchmark::State& st, bool ensemble) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  ForwardFixture f("driving", B, ensemble ? 1 : K, ensemble ? K : 1);
  std::vector<float> out(static_cast<size_t>(B) * f.model.config.src_len * K * f.model.config.out_dim);
  for (auto _ : st) {
    nn::model_forward(f.model, f.src.data(), B, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  forward_counters(st, B, K);
}
void BM_cuda_forward_multi(benchmark::State& st) { gpu_forward(st, false); }
void BM_cuda_forward_ensemble(benchmark::State& st) { gpu_forward(st, true); }
void BM_cuda_forward_multi_layered(benchmark::State& st) { gpu_forward(st, false, cuda::ForwardImpl::layered_cublas); }
// Args: B, K, index into cuda::fused_block_shapes().
void BM_cuda_forward_multi_shape(benchmark::State& st) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const cuda::FusedBlockShape shape = cuda::fused_block_shapes().at(static_cast<size_t>(st.range(2)));
  ForwardFixture f("driving", B, K, 1);
  f.dm.fused_shape = shape;
  bench::time_on_device(st, [&](cudaStream_t s) {
    cuda::model_forward(f.dm, f.d_src.data(), B, f.d_out.data(), s, cuda::ForwardImpl::fused_block_per_problem);
  });
  forward_counters(st, B, K);
  st.SetLabel(std::to_string(shape.threads) + " threads x " + std::to_string(shape.rows) + " rows");
}
void BM_cpu_forward_multi(benchmark::State& st) { cpu_forward(st, false); }
void BM_cpu_forward_ensemble(benchmark::State& st) { cpu_forward(st, true); }
#define FWD_K {1, 2, 4, 8, 16, 32, 64, 128}
BENCHMARK(BM_cuda_forward_multi)->ArgsProduct({{1, 64, 256, 1024, 4096}, FWD_K})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cuda_forward_multi_shape)->ArgsProduct({{1, 64, 1024}, {32}, {0, 1, 2, 3}})->ArgNames({"B", "K", "shape"})->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cuda_forward_multi_layered)->ArgsProduct({{1, 64, 256, 1024, 4096}, {1, 32, 128}})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cuda_forward_ensemble)->ArgsProduct({{1, 64, 1024}, FWD_K})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cpu_forward_multi)->ArgsProduct({{1, 64}, FWD_K})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_cpu_forward_ensemble)->ArgsProduct({{1}, FWD_K})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseRealTime();

//! One MISO step of a task on the device: fused forward -> candidates -> K solves (the task's
//! paper optimizer at the online preset, multiple mode) -> Λ.
struct MisoStep {
  ForwardFixture fw;
  SolveFixture sv;
  cuda::ControlScaler cs{};
  cuda::SolverImpl impl;
  int H, nu;
  MisoStep(const std::string& task, Optimizer opt, int B, int K, cuda::SolverImpl i)
      : fw(task, B, K), sv(task, B, K, opt), impl(i), H(task_shape(task).horizon), nu(task_shape(task).nu) {
    MISO_CHECK(fw.model.config.src_len == H, "MisoStep: the model's src_len ", fw.model.config.src_len, " != horizon ", H);
    for (int d = 0; d < nu; ++d) { cs.mean[d] = 0.f; cs.scale[d] = 0.3f; }
  }
  void enqueue(cudaStream_t s) {
    cuda::model_forward(fw.dm, fw.d_src.data(), sv.B, fw.d_out.data(), s);
    cuda::outputs_to_candidates(fw.d_out.data(), sv.B, H, sv.K, nu, cs, sv.c.data(), s);
    cuda::launch_solve<float>(sv.task, sv.v, sv.dopt, Mode::Multiple, {}, impl, s);
  }
};
// Args: B, K, graph (0: plain launches, 1: the step captured once in a CUDA graph and replayed),
// warp (kernel version of the solver). Target (driving): B=1 <= 100 us.
void gpu_miso_step(benchmark::State& st, const std::string& task, Optimizer opt) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const bool graph = st.range(2) != 0;
  MisoStep m(task, opt, B, K, st.range(3) ? cuda::SolverImpl::warp_per_candidate : cuda::SolverImpl::thread_per_candidate);
  cudaGraphExec_t exec = nullptr;
  if (graph) {
    cuda::Stream cap;
    m.enqueue(cap.get());  // the layered forward sizes its workspace at its first call: not inside the capture
    cap.sync();
    cudaGraph_t g;
    MISO_CUDA_CHECK(cudaStreamBeginCapture(cap.get(), cudaStreamCaptureModeThreadLocal));
    m.enqueue(cap.get());
    MISO_CUDA_CHECK(cudaStreamEndCapture(cap.get(), &g));
    MISO_CUDA_CHECK(cudaGraphInstantiate(&exec, g, 0));
    MISO_CUDA_CHECK(cudaGraphDestroy(g));
  }
  bench::time_on_device(st, [&](cudaStream_t s) {
    if (graph) MISO_CUDA_CHECK(cudaGraphLaunch(exec, s));
    else m.enqueue(s);
  });
  if (exec) MISO_CUDA_CHECK(cudaGraphExecDestroy(exec));
  st.SetItemsProcessed(static_cast<int64_t>(st.iterations()) * B * K);
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
  st.SetLabel(std::string(graph ? "graph " : "launches ") + cuda::solver_impl_name(m.impl));
}
void BM_cuda_miso_step_cartpole_boxddp(benchmark::State& st) { gpu_miso_step(st, "cartpole", Optimizer::BoxDdp); }
void BM_cuda_miso_step_reacher_mppi(benchmark::State& st) { gpu_miso_step(st, "reacher", Optimizer::Mppi); }
void BM_cuda_miso_step_driving_ilqr(benchmark::State& st) { gpu_miso_step(st, "driving", Optimizer::Ilqr); }
#define STEP_ARGS ->ArgsProduct({{1, 64, 1024}, {32}, {0, 1}, {0, 1}})->ArgNames({"B", "K", "graph", "warp"}) \
    ->Unit(benchmark::kMicrosecond)->UseManualTime()
BENCHMARK(BM_cuda_miso_step_cartpole_boxddp) STEP_ARGS;
BENCHMARK(BM_cuda_miso_step_reacher_mppi) STEP_ARGS;
BENCHMARK(BM_cuda_miso_step_driving_ilqr) STEP_ARGS;

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (cuda::visible_device_count() > 0) {
    cudaDeviceProp p{};
    MISO_CUDA_CHECK(cudaGetDeviceProperties(&p, 0));
    benchmark::AddCustomContext("device", p.name);
    benchmark::AddCustomContext("sm_count", std::to_string(p.multiProcessorCount));
  } else {
    benchmark::AddCustomContext("device", "none");
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
