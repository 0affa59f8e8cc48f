// GPU benchmarks side by side with the CPU ones they replace, in one program so one run on one
// machine gives both (bench/results/cuda_*): BM_<backend>_<op>. GPU times are CUDA-event times of
// device work only (UseManualTime), inputs already on the device; CPU times are wall time of the
// same call with OpenMP. Everything is allocated before the timed loop. main() names the card.
#include <benchmark/benchmark.h>

#include <cuda_runtime_api.h>

#include <random>
#include <string>
#include <vector>

#include "cuda/common/buffer.h"
#include "cuda/device_info.h"
#include "cuda/nn/candidates.h"
#include "cuda/nn/fused_forward.h"
#include "cuda/solvers/solve.h"
#include "miso/nn/model.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace {

using namespace miso;

//! B problems x K candidates of a task on host and device, and the device workspace of a solve.
struct SolveFixture {
  std::string task;
  int B, K;
  ProblemBatch<float> pb;
  std::vector<float> cand;
  SolverOptions options;
  cuda::DeviceBuffer<float> x0, ref, c, u, x, cost, icost;
  cuda::DeviceBuffer<std::uint32_t> ids;
  cuda::DeviceBuffer<int> iters, sel;
  cuda::DeviceBuffer<std::uint8_t> div;
  cuda::DeviceBuffer<double> total;
  cuda::SolveView<float> v;
  cuda::dev::Options dopt{};
  SolveFixture(const std::string& t, int B_, int K_, Optimizer opt, int iterations = 0) : task(t), B(B_), K(K_) {
    pb = sample_problems<float>(task, B, 12345);
    const TaskShape sh = task_shape(task);
    std::mt19937_64 g(1);
    std::normal_distribution<float> n(0.f, 0.3f);
    cand.resize(static_cast<size_t>(B) * K * sh.horizon * sh.nu);
    for (auto& e : cand) e = n(g);
    options = online_preset(task, opt);
    if (iterations > 0) { options.ilqr.iterations = iterations; options.boxddp.iterations = iterations; }
    const size_t nk = static_cast<size_t>(B) * K;
    x0.resize(pb.x0.size()); ref.resize(pb.reference.size()); c.resize(cand.size()); u.resize(cand.size());
    x.resize(nk * (sh.horizon + 1) * sh.nx); cost.resize(nk); icost.resize(nk); ids.resize(B); iters.resize(nk);
    sel.resize(B); div.resize(nk); total.resize(nk * options.mppi.samples);
    std::vector<std::uint32_t> h_ids(B);
    for (int b = 0; b < B; ++b) h_ids[b] = b;
    x0.upload(pb.x0.data(), pb.x0.size()); ref.upload(pb.reference.data(), pb.reference.size());
    c.upload(cand.data(), cand.size()); ids.upload(h_ids.data(), B);
    v.B = B; v.K = K; v.x0 = x0.data(); v.ref = ref.data(); v.ids = ids.data(); v.candidates = c.data(); v.u = u.data();
    v.x = x.data(); v.cost = cost.data(); v.initial_cost = icost.data(); v.iterations = iters.data(); v.diverged = div.data();
    v.selected = sel.data(); v.mppi_total = total.data();
    dopt = cuda::make_device_options(options, sh.nx, sh.nu, sh.horizon);
    MISO_CUDA_CHECK(cudaDeviceSynchronize());
  }
};

void gpu_solve(benchmark::State& st, const std::string& task, Optimizer opt, cuda::SolverImpl impl, int iterations = 0) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  SolveFixture f(task, B, K, opt, iterations);
  cuda::Stream s;
  cuda::Event t0, t1;
  for (int w = 0; w < 3; ++w) cuda::launch_solve<float>(task, f.v, f.dopt, Mode::Multiple, {}, impl, s.get());
  s.sync();
  for (auto _ : st) {
    t0.record(s.get());
    cuda::launch_solve<float>(task, f.v, f.dopt, Mode::Multiple, {}, impl, s.get());
    t1.record(s.get());
    st.SetIterationTime(t1.ms_since(t0) * 1e-3);
  }
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
  st.SetLabel(cuda::solver_impl_name(impl));
}
void cpu_solve(benchmark::State& st, const std::string& task, Optimizer opt, int iterations = 0) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  SolveFixture f(task, B, K, opt, iterations);
  for (auto _ : st) {
    auto r = solve<float>(f.pb, f.cand.data(), K, f.options, Mode::Multiple);
    benchmark::DoNotOptimize(r.selected.data());
  }
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
}

// The paper's pairs at the online budget, multiple mode (K optimizer runs per problem, then Λ).
void BM_cuda_solve_cartpole_boxddp(benchmark::State& st) { gpu_solve(st, "cartpole", Optimizer::BoxDdp, cuda::SolverImpl::thread_per_candidate); }
void BM_cpu_solve_cartpole_boxddp(benchmark::State& st) { cpu_solve(st, "cartpole", Optimizer::BoxDdp); }
void BM_cuda_solve_reacher_mppi_thread(benchmark::State& st) { gpu_solve(st, "reacher", Optimizer::Mppi, cuda::SolverImpl::thread_per_candidate); }
void BM_cuda_solve_reacher_mppi_warp(benchmark::State& st) { gpu_solve(st, "reacher", Optimizer::Mppi, cuda::SolverImpl::warp_per_candidate); }
void BM_cpu_solve_reacher_mppi(benchmark::State& st) { cpu_solve(st, "reacher", Optimizer::Mppi); }
void BM_cuda_solve_driving_ilqr(benchmark::State& st) { gpu_solve(st, "driving", Optimizer::Ilqr, cuda::SolverImpl::thread_per_candidate); }
void BM_cuda_solve_driving_ilqr_warp(benchmark::State& st) { gpu_solve(st, "driving", Optimizer::Ilqr, cuda::SolverImpl::warp_per_candidate); }
void BM_cpu_solve_driving_ilqr(benchmark::State& st) { cpu_solve(st, "driving", Optimizer::Ilqr); }
// Target: B=1024 x K=32 x 20 iLQR iterations >= 20 000 problems/s.
void BM_cuda_solve_driving_ilqr20(benchmark::State& st) { gpu_solve(st, "driving", Optimizer::Ilqr, cuda::SolverImpl::thread_per_candidate, 20); }
void BM_cuda_solve_driving_ilqr20_warp(benchmark::State& st) { gpu_solve(st, "driving", Optimizer::Ilqr, cuda::SolverImpl::warp_per_candidate, 20); }
void BM_cpu_solve_driving_ilqr20(benchmark::State& st) { cpu_solve(st, "driving", Optimizer::Ilqr, 20); }

#define SOLVE_ARGS ->ArgsProduct({{1, 64, 1024}, {32}})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_cuda_solve_cartpole_boxddp) SOLVE_ARGS->UseManualTime();
BENCHMARK(BM_cpu_solve_cartpole_boxddp) SOLVE_ARGS->UseRealTime();
BENCHMARK(BM_cuda_solve_reacher_mppi_thread) SOLVE_ARGS->UseManualTime();
BENCHMARK(BM_cuda_solve_reacher_mppi_warp) SOLVE_ARGS->UseManualTime();
BENCHMARK(BM_cpu_solve_reacher_mppi) SOLVE_ARGS->UseRealTime();
BENCHMARK(BM_cuda_solve_driving_ilqr) SOLVE_ARGS->UseManualTime();
BENCHMARK(BM_cuda_solve_driving_ilqr_warp) SOLVE_ARGS->UseManualTime();
BENCHMARK(BM_cpu_solve_driving_ilqr) SOLVE_ARGS->UseRealTime();
BENCHMARK(BM_cuda_solve_driving_ilqr20)->Args({1024, 32})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cuda_solve_driving_ilqr20_warp)->Args({1024, 32})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cpu_solve_driving_ilqr20)->Args({64, 32})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseRealTime();

//! A random driving model of K outputs and standardized inputs for B problems.
struct ForwardFixture {
  nn::Model model;
  cuda::DeviceModel dm;
  std::vector<float> src;
  cuda::DeviceBuffer<float> d_src, d_out;
  ForwardFixture(int B, int K) {
    model = nn::make_model("driving", nn::default_config("driving", K), nn::ModelKind::Transformer, 1, 7);
    dm = cuda::upload_model(model);
    const auto& c = model.config;
    std::mt19937_64 g(3);
    std::normal_distribution<float> n(0.f, 1.f);
    src.resize(static_cast<size_t>(B) * c.src_len * c.src_dim);
    for (auto& e : src) e = n(g);
    d_src.resize(src.size());
    d_src.upload(src.data(), src.size());
    d_out.resize(static_cast<size_t>(B) * c.src_len * K * c.out_dim);
    MISO_CUDA_CHECK(cudaDeviceSynchronize());
  }
};

// Target: B=1, K=32 <= 20 us, flat in K up to 128.
void BM_cuda_forward_fused(benchmark::State& st) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  ForwardFixture f(B, K);
  cuda::Stream s;
  cuda::Event t0, t1;
  for (int w = 0; w < 3; ++w) cuda::model_forward(f.dm, f.d_src.data(), B, f.d_out.data(), s.get());
  s.sync();
  for (auto _ : st) {
    t0.record(s.get());
    cuda::model_forward(f.dm, f.d_src.data(), B, f.d_out.data(), s.get());
    t1.record(s.get());
    st.SetIterationTime(t1.ms_since(t0) * 1e-3);
  }
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
}
void BM_cpu_forward(benchmark::State& st) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  ForwardFixture f(B, K);
  std::vector<float> out(static_cast<size_t>(B) * f.model.config.src_len * K * f.model.config.out_dim);
  for (auto _ : st) {
    nn::model_forward(f.model, f.src.data(), B, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_cuda_forward_fused)->ArgsProduct({{1, 64, 1024}, {1, 32, 64, 128}})->ArgNames({"B", "K"})
    ->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cpu_forward)->ArgsProduct({{1, 64}, {32}})->ArgNames({"B", "K"})->Unit(benchmark::kMicrosecond)->UseRealTime();

//! One MISO driving step on the device: fused forward -> candidates -> 32 iLQR x 2 iterations -> Λ.
struct MisoStep {
  ForwardFixture fw;
  SolveFixture sv;
  cuda::ControlScaler cs{};
  cuda::SolverImpl impl;
  MisoStep(int B, int K, cuda::SolverImpl i) : fw(B, K), sv("driving", B, K, Optimizer::Ilqr), impl(i) {
    for (int d = 0; d < 2; ++d) { cs.mean[d] = 0.f; cs.scale[d] = 0.3f; }
  }
  void enqueue(cudaStream_t s) {
    cuda::model_forward(fw.dm, fw.d_src.data(), sv.B, fw.d_out.data(), s);
    cuda::outputs_to_candidates(fw.d_out.data(), sv.B, 40, sv.K, 2, cs, sv.c.data(), s);
    cuda::launch_solve<float>("driving", sv.v, sv.dopt, Mode::Multiple, {}, impl, s);
  }
};
// Target: B=1 <= 100 us. Plain launches, and the same step captured once in a CUDA graph and replayed.
void BM_cuda_miso_step_driving(benchmark::State& st) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const bool graph = st.range(2) != 0;
  MisoStep m(B, K, st.range(3) ? cuda::SolverImpl::warp_per_candidate : cuda::SolverImpl::thread_per_candidate);
  cuda::Stream s;
  cuda::Event t0, t1;
  cudaGraphExec_t exec = nullptr;
  if (graph) {
    cudaGraph_t g;
    MISO_CUDA_CHECK(cudaStreamBeginCapture(s.get(), cudaStreamCaptureModeThreadLocal));
    m.enqueue(s.get());
    MISO_CUDA_CHECK(cudaStreamEndCapture(s.get(), &g));
    MISO_CUDA_CHECK(cudaGraphInstantiate(&exec, g, 0));
    MISO_CUDA_CHECK(cudaGraphDestroy(g));
  }
  auto step = [&]() {
    if (graph) MISO_CUDA_CHECK(cudaGraphLaunch(exec, s.get()));
    else m.enqueue(s.get());
  };
  for (int w = 0; w < 3; ++w) step();
  s.sync();
  for (auto _ : st) {
    t0.record(s.get());
    step();
    t1.record(s.get());
    st.SetIterationTime(t1.ms_since(t0) * 1e-3);
  }
  if (exec) MISO_CUDA_CHECK(cudaGraphExecDestroy(exec));
  st.SetLabel(std::string(graph ? "graph " : "launches ") + cuda::solver_impl_name(m.impl));
}
BENCHMARK(BM_cuda_miso_step_driving)->ArgsProduct({{1, 64}, {32}, {0, 1}, {0, 1}})->ArgNames({"B", "K", "graph", "warp"})
    ->Unit(benchmark::kMicrosecond)->UseManualTime();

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
