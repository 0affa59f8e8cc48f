// BM_cpu_solve_<task>: one miso::solve call (multiple mode: K optimizer runs per problem, then Λ) at
// the paper's online budget, B problems x K candidates; everything allocated before the loop.
#include <benchmark/benchmark.h>

#include <random>
#include <thread>

#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace {

struct SolveFixture {
  miso::ProblemBatch<float> pb;
  std::vector<float> candidates;
  miso::SolverOptions options;
  SolveFixture(const std::string& task, int B, int K, bool oracle) {
    pb = miso::sample_problems<float>(task, B, 12345);
    const auto sh = miso::task_shape(task);
    std::mt19937_64 g(1);
    std::normal_distribution<float> n(0.f, 0.3f);
    candidates.resize(static_cast<size_t>(B) * K * sh.horizon * sh.nu);
    for (auto& c : candidates) c = n(g);
    const auto opt = miso::default_optimizer(task);
    options = oracle ? miso::oracle_preset(task, opt) : miso::online_preset(task, opt);
  }
};

void run(benchmark::State& st, const std::string& task, miso::Mode mode, bool oracle = false) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  SolveFixture f(task, B, K, oracle);
  for (auto _ : st) {
    auto r = miso::solve<float>(f.pb, f.candidates.data(), K, f.options, mode);
    benchmark::DoNotOptimize(r.selected.data());
  }
  st.SetItemsProcessed(st.iterations() * int64_t(B) * (mode == miso::Mode::Multiple ? K : 1));  // candidate-solves/s
  st.counters["problems/s"] = benchmark::Counter(double(st.iterations()) * B, benchmark::Counter::kIsRate);
}

void BM_cpu_solve_cartpole(benchmark::State& st) { run(st, "cartpole", miso::Mode::Multiple); }
void BM_cpu_solve_reacher(benchmark::State& st) { run(st, "reacher", miso::Mode::Multiple); }
void BM_cpu_solve_driving(benchmark::State& st) { run(st, "driving", miso::Mode::Multiple); }
void BM_cpu_solve_toy(benchmark::State& st) { run(st, "toy", miso::Mode::Multiple); }
void BM_cpu_solve_single_driving(benchmark::State& st) { run(st, "driving", miso::Mode::Single); }
void BM_cpu_solve_oracle_driving(benchmark::State& st) { run(st, "driving", miso::Mode::Multiple, true); }

#define MISO_SOLVE_ARGS ->ArgsProduct({{1, 64}, {1, 32}})->ArgNames({"B", "K"})->UseRealTime()->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_cpu_solve_cartpole) MISO_SOLVE_ARGS;
BENCHMARK(BM_cpu_solve_reacher) MISO_SOLVE_ARGS;
BENCHMARK(BM_cpu_solve_driving) MISO_SOLVE_ARGS;
BENCHMARK(BM_cpu_solve_toy) MISO_SOLVE_ARGS;
BENCHMARK(BM_cpu_solve_single_driving) MISO_SOLVE_ARGS;
BENCHMARK(BM_cpu_solve_oracle_driving)->Args({1, 32})->Args({64, 32})->ArgNames({"B", "K"})->UseRealTime()->Unit(benchmark::kMicrosecond);
#undef MISO_SOLVE_ARGS

}  // namespace
