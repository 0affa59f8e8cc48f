// One MPPI iteration of MPPI-Generic's cart-pole (../shared/spec/mppi_generic_cartpole.md: H 100,
// noise std 5, lambda 0.25) at 256, 2 048 and 16 384 samples, on the CPU and the GPU, so that miso's
// MPPI can be timed beside MPPI-Generic's computeControl on the same card. The state is the spec's
// zero state, the nominal sequence zero; float, as the closed loop runs.
//
//   BM_cpu_mppi_generic_cartpole/samples:N        miso::host::mppi_solve, one update (noise, rollouts,
//       weights, update, the final rollout): the solver as a user of miso/solvers/mppi.hpp calls it.
//       Its sample loop runs on every OpenMP thread (OMP_NUM_THREADS) from 1024 sample-steps.
//   BM_cpu_mppi_generic_cartpole_solve/samples:N  the same through miso::solve (B = K = 1: the
//       initial rollout and the selection added; the batch driver's loop over candidates has one
//       item, which runs on the calling thread, so the sample loop is shared as above).
//   BM_cpu_mppi_generic_cartpole_horizon/H:N      mppi_solve at 2 048 samples, horizon 25 to 200 (the
//       task with another H: the same dynamics and cost).
//   BM_cuda_mppi_generic_cartpole/samples:N       miso::cuda::solve from host arrays (upload, kernels,
//       download, sync: "host overheads included", as MPPI-Generic's computeControl is timed);
//       B = K = 1, so the block-per-candidate MPPI kernel (cuda/solvers/mppi_block.cuh).
//   BM_cuda_mppi_generic_cartpole_device/samples:N  launch_solve on device arrays + stream sync only.
// The CUDA ones are compiled where miso has its CUDA backend and skip without a visible GPU.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "miso/solve.hpp"
#include "miso/solvers/mppi.hpp"
#include "mppi_generic_cartpole_task.hpp"
#include "register_mppi_generic_cartpole.hpp"

#if defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
#include <cuda_runtime_api.h>

#include "cuda/common/buffer.h"
#include "cuda/device_info.h"
#include "cuda/solvers/solve.h"
#endif

namespace {

using mppi_generic::CartpoleTask;

//! The cart-pole task with horizon N (for the horizon sweep only; not registered).
template <int N>
struct CartpoleWithHorizon : CartpoleTask {
  static constexpr int H = N;
};

//! One update of `samples` samples from zero force at the zero state, mppi_solve called directly.
template <class Task>
void run_mppi_solve(benchmark::State& st, int samples) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const typename Task::Params p{};
  const miso::SolverOptions o = mppi_generic::spec_mppi_options(samples);
  std::vector<float> ref((H + 1) * NX), u(H * NU), x((H + 1) * NX);
  double goal[NX];
  mppi_generic::cartpole_goal(goal);
  for (int t = 0; t <= H; ++t)
    for (int i = 0; i < NX; ++i) ref[t * NX + i] = static_cast<float>(goal[i]);
  const float x0[NX] = {0, 0, 0, 0};
  miso::host::CandidateContext ctx;
  float cost = 0;
  for (auto _ : st) {
    std::fill(u.begin(), u.end(), 0.f);
    miso::host::mppi_solve<Task, float>(p, o.mppi, ctx, x0, ref.data(), u.data(), x.data(), &cost);
    benchmark::DoNotOptimize(cost);
  }
  st.counters["samples/s"] = benchmark::Counter(double(st.iterations()) * samples, benchmark::Counter::kIsRate);
  st.counters["sample-steps/s"] = benchmark::Counter(double(st.iterations()) * samples * H, benchmark::Counter::kIsRate);
}

void BM_cpu_mppi_generic_cartpole(benchmark::State& st) { run_mppi_solve<CartpoleTask>(st, static_cast<int>(st.range(0))); }

void BM_cpu_mppi_generic_cartpole_horizon(benchmark::State& st) {
  switch (st.range(0)) {
    case 25: run_mppi_solve<CartpoleWithHorizon<25>>(st, 2048); break;
    case 50: run_mppi_solve<CartpoleWithHorizon<50>>(st, 2048); break;
    case 100: run_mppi_solve<CartpoleWithHorizon<100>>(st, 2048); break;
    case 200: run_mppi_solve<CartpoleWithHorizon<200>>(st, 2048); break;
    default: st.SkipWithError("horizon not instantiated"); break;
  }
}

//! One problem at the zero state toward the spec's goal, B = 1.
miso::ProblemBatch<float> spec_problem() {
  miso::ProblemBatch<float> pb;
  pb.task = CartpoleTask::kName;
  pb.B = 1;
  pb.x0.assign(CartpoleTask::NX, 0.f);
  double goal[CartpoleTask::NX];
  mppi_generic::cartpole_goal(goal);
  for (int t = 0; t <= CartpoleTask::H; ++t)
    for (double g : goal) pb.reference.push_back(static_cast<float>(g));
  return pb;
}

void BM_cpu_mppi_generic_cartpole_solve(benchmark::State& st) {
  const int samples = static_cast<int>(st.range(0));
  const auto pb = spec_problem();
  const std::vector<float> u(CartpoleTask::H * CartpoleTask::NU, 0.f);
  const miso::SolverOptions o = mppi_generic::spec_mppi_options(samples);
  for (auto _ : st) {
    auto r = miso::solve<float>(pb, u.data(), 1, o, miso::Mode::Multiple);
    benchmark::DoNotOptimize(r.cost.data());
  }
  st.counters["samples/s"] = benchmark::Counter(double(st.iterations()) * samples, benchmark::Counter::kIsRate);
}

#define MISO_SAMPLES ->Arg(256)->Arg(2048)->Arg(16384)->ArgNames({"samples"})->UseRealTime()->MinTime(0.2)->Unit(benchmark::kMillisecond)
BENCHMARK(BM_cpu_mppi_generic_cartpole) MISO_SAMPLES;
BENCHMARK(BM_cpu_mppi_generic_cartpole_solve) MISO_SAMPLES;
BENCHMARK(BM_cpu_mppi_generic_cartpole_horizon)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->ArgNames({"H"})->UseRealTime()
    ->MinTime(0.2)->Unit(benchmark::kMillisecond);

#if defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
void BM_cuda_mppi_generic_cartpole(benchmark::State& st) {
  if (miso::cuda::visible_device_count() == 0) {
    st.SkipWithError("no CUDA device visible");
    return;
  }
  const int samples = static_cast<int>(st.range(0));
  const auto pb = spec_problem();
  const std::vector<float> u(CartpoleTask::H * CartpoleTask::NU, 0.f);
  const miso::SolverOptions o = mppi_generic::spec_mppi_options(samples);
  miso::cuda::solve<float>(pb, u.data(), 1, o, miso::Mode::Multiple);  // warm-up: workspace, module load
  for (auto _ : st) {
    auto r = miso::cuda::solve<float>(pb, u.data(), 1, o, miso::Mode::Multiple);
    benchmark::DoNotOptimize(r.cost.data());
  }
  st.counters["samples/s"] = benchmark::Counter(double(st.iterations()) * samples, benchmark::Counter::kIsRate);
}

void BM_cuda_mppi_generic_cartpole_device(benchmark::State& st) {
  if (miso::cuda::visible_device_count() == 0) {
    st.SkipWithError("no CUDA device visible");
    return;
  }
  constexpr int NX = CartpoleTask::NX, NU = CartpoleTask::NU, H = CartpoleTask::H;
  const int samples = static_cast<int>(st.range(0));
  const auto pb = spec_problem();
  const std::vector<float> u(H * NU, 0.f);
  const std::uint32_t id = 0;
  const miso::SolverOptions so = mppi_generic::spec_mppi_options(samples);
  const miso::cuda::dev::Options o = miso::cuda::make_device_options(so, NX, NU, H);
  miso::cuda::DeviceBuffer<float> x0(NX), ref(pb.reference.size()), c(u.size()), uo(u.size()), x((H + 1) * NX), cost(1), icost(1);
  miso::cuda::DeviceBuffer<std::uint32_t> ids(1);
  miso::cuda::DeviceBuffer<int> iters(1), sel(1);
  miso::cuda::DeviceBuffer<std::uint8_t> div(1);
  miso::cuda::DeviceBuffer<double> total(samples);
  x0.upload(pb.x0.data(), NX);
  ref.upload(pb.reference.data(), pb.reference.size());
  c.upload(u.data(), u.size());
  ids.upload(&id, 1);
  miso::cuda::SolveView<float> v;
  v.B = 1; v.K = 1; v.x0 = x0.data(); v.ref = ref.data(); v.ids = ids.data(); v.candidates = c.data();
  v.u = uo.data(); v.x = x.data(); v.cost = cost.data(); v.initial_cost = icost.data(); v.iterations = iters.data();
  v.diverged = div.data(); v.selected = sel.data(); v.mppi_total = total.data();
  const auto impl = miso::cuda::default_impl(so, 1);
  for (auto _ : st) {
    miso::cuda::launch_solve<float>(CartpoleTask::kName, v, o, miso::Mode::Multiple, {}, impl, nullptr);
    if (cudaStreamSynchronize(nullptr) != cudaSuccess) {
      st.SkipWithError("CUDA error");
      return;
    }
  }
  st.counters["samples/s"] = benchmark::Counter(double(st.iterations()) * samples, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_cuda_mppi_generic_cartpole) MISO_SAMPLES;
BENCHMARK(BM_cuda_mppi_generic_cartpole_device) MISO_SAMPLES;
#endif
#undef MISO_SAMPLES

}  // namespace

int main(int argc, char** argv) {
  mppi_generic::register_cartpole_task();  // miso::solve finds the task by name (and its GPU kernels)
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
