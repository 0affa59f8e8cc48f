// BM_cpu_solve_<task>_<optimizer>: one miso::solve call in multiple mode (K optimizer runs per
// problem, then Λ) over a B x K x iters grid, iters being the optimizer's iteration cap (box-DDP
// lqr_iter, MPPI updates, iLQR iterations; the rest of the budget is the online preset). Box-DDP may
// stop before the cap, so `iters_run` reports the mean iterations actually run per candidate.
// Problems and candidates are made before the timed loop; solve() itself allocates its result.
#include <benchmark/benchmark.h>

#include <random>

#include "miso/options.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"
#include "kernels/tasks/driving.hpp"
#include "miso/solvers/ilqr.hpp"
#include "miso/solvers/ilqr_lanes.hpp"

namespace {

struct SolveFixture {
  miso::ProblemBatch<float> pb;
  std::vector<float> candidates;
  miso::SolverOptions options;
  SolveFixture(const std::string& task, miso::Optimizer opt, int B, int K, int iters) {
    pb = miso::sample_problems<float>(task, B, 12345);
    const auto sh = miso::task_shape(task);
    std::mt19937_64 g(1);
    std::normal_distribution<float> n(0.f, 0.3f);
    candidates.resize(static_cast<size_t>(B) * K * sh.horizon * sh.nu);
    for (auto& c : candidates) c = n(g);
    options = miso::online_preset(task, opt);
    if (iters > 0) {
      options.boxddp.iterations = iters;
      options.mppi.updates = iters;
      options.ilqr.iterations = iters;
    }
  }
};

void run(benchmark::State& st, const std::string& task, miso::Optimizer opt, miso::Mode mode) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  const int iters = st.range(2) > 0 ? static_cast<int>(st.range(2)) : 0;
  SolveFixture f(task, opt, B, K, iters);
  double iters_run = 0;
  for (auto _ : st) {
    auto r = miso::solve<float>(f.pb, f.candidates.data(), K, f.options, mode);
    benchmark::DoNotOptimize(r.selected.data());
    for (int it : r.iterations) iters_run += it;
  }
  const int solves = mode == miso::Mode::Multiple ? K : 1;
  st.SetItemsProcessed(st.iterations() * int64_t(B) * solves);  // candidate-solves/s
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
  st.counters["iters_run"] = iters_run / (double(st.iterations()) * B * solves);
}

using miso::Mode;
using miso::Optimizer;
void BM_cpu_solve_cartpole_boxddp(benchmark::State& st) { run(st, "cartpole", Optimizer::BoxDdp, Mode::Multiple); }
void BM_cpu_solve_reacher_mppi(benchmark::State& st) { run(st, "reacher", Optimizer::Mppi, Mode::Multiple); }
void BM_cpu_solve_driving_ilqr(benchmark::State& st) { run(st, "driving", Optimizer::Ilqr, Mode::Multiple); }
void BM_cpu_solve_toy_boxddp(benchmark::State& st) { run(st, "toy", Optimizer::BoxDdp, Mode::Multiple); }
// Single mode: Λ on the initial candidates, one optimizer run per problem (K only costs rollouts).
void BM_cpu_solve_single_driving_ilqr(benchmark::State& st) { run(st, "driving", Optimizer::Ilqr, Mode::Single); }

// MPPI as sampling-MPC users run it: one update of one candidate with many samples (the CPU twin of a
// GPU sample-parallel kernel, issue #15 item 3). Args: samples. Reacher (its horizon; MPPI-Generic's
// cart-pole at H = 100 is not a task here yet).
void BM_cpu_mppi_samples_reacher(benchmark::State& st) {
  SolveFixture f("reacher", Optimizer::Mppi, 1, 1, 1);
  f.options.mppi.samples = static_cast<int>(st.range(0));
  for (auto _ : st) {
    auto r = miso::solve<float>(f.pb, f.candidates.data(), 1, f.options, Mode::Multiple);
    benchmark::DoNotOptimize(r.selected.data());
  }
  st.counters["samples/s"] = benchmark::Counter(double(st.iterations()) * st.range(0), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_cpu_mppi_samples_reacher)->Arg(256)->Arg(2048)->Arg(16384)->ArgNames({"samples"})->UseRealTime()
    ->MinTime(0.1)->Unit(benchmark::kMillisecond);

// iLQR's two CPU paths side by side on one thread: 32 driving candidates solved one at a time
// (ilqr_solve, float) or eight at a time (ilqr_solve_lanes: baseline, or its AVX2 compilation), the
// same bits either way. Args: path (0 one at a time, 1 lanes, 2 lanes AVX2), iterations.
// items/s: candidate-iterations per second (1e6 / items/s = µs per candidate-iteration).
void BM_cpu_ilqr_driving_lanes(benchmark::State& st) {
  using Task = miso::DrivingTask;
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H, K = 32, W = miso::host::kLanes;
  const int path = static_cast<int>(st.range(0)), iters = static_cast<int>(st.range(1));
  if (path == 2 && miso::host::best_lane_kernels() != miso::host::LaneKernels::Avx2) {
    st.SkipWithError("this CPU has no AVX2");
    return;
  }
  SolveFixture f("driving", miso::Optimizer::Ilqr, 1, K, iters);
  const Task::Params p{};
  std::vector<float> u(f.candidates.size()), x(static_cast<size_t>(K) * (H + 1) * NX), cost(K);
  for (auto _ : st) {
    u = f.candidates;
    if (path == 0) {
      for (int k = 0; k < K; ++k)
        miso::host::ilqr_solve<Task, float>(p, f.options.ilqr, {}, f.pb.x0.data(), f.pb.reference.data(),
                                            u.data() + k * H * NU, x.data() + k * (H + 1) * NX, &cost[k]);
    } else {
      for (int g = 0; g < K; g += W) {
        const float *x0s[W], *refs[W];
        float *us[W], *xs[W];
        for (int l = 0; l < W; ++l) {
          x0s[l] = f.pb.x0.data();
          refs[l] = f.pb.reference.data();
          us[l] = u.data() + (g + l) * H * NU;
          xs[l] = x.data() + (g + l) * (H + 1) * NX;
        }
        miso::host::ilqr_solve_lanes<Task>(p, f.options.ilqr, {}, W, x0s, refs, us, xs, cost.data() + g,
                                           path == 2 ? miso::host::LaneKernels::Avx2 : miso::host::LaneKernels::Generic);
      }
    }
    benchmark::DoNotOptimize(cost.data());
  }
  st.SetItemsProcessed(st.iterations() * int64_t(K) * iters);
}
BENCHMARK(BM_cpu_ilqr_driving_lanes)->ArgsProduct({{0, 1, 2}, {1, 10}})->ArgNames({"path", "iters"})->UseRealTime()
    ->MinTime(0.2)->Unit(benchmark::kMicrosecond);

// The full grid; the slowest point (driving, B=1024, K=128, iters=10) is about 10 s per call here,
// so MinTime is short and such points run one iteration per repetition.
#define MISO_SOLVE_GRID                                                                                 \
  ->ArgsProduct({{1, 64, 1024}, {1, 8, 32, 128}, {1, 2, 10}})->ArgNames({"B", "K", "iters"})->UseRealTime() \
      ->MinTime(0.1)->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_cpu_solve_cartpole_boxddp) MISO_SOLVE_GRID;
BENCHMARK(BM_cpu_solve_reacher_mppi) MISO_SOLVE_GRID;
BENCHMARK(BM_cpu_solve_driving_ilqr) MISO_SOLVE_GRID;
BENCHMARK(BM_cpu_solve_toy_boxddp)->ArgsProduct({{1, 64, 1024}, {1, 32}, {2}})->ArgNames({"B", "K", "iters"})->UseRealTime()
    ->MinTime(0.1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_cpu_solve_single_driving_ilqr)->ArgsProduct({{1, 64, 1024}, {1, 32}, {2}})->ArgNames({"B", "K", "iters"})
    ->UseRealTime()->MinTime(0.1)->Unit(benchmark::kMicrosecond);
#undef MISO_SOLVE_GRID

}  // namespace
