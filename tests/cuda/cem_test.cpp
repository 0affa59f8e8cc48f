// The CUDA CEM (cuda/solvers/cem.cuh) against the CPU CEM (miso/solvers/cem.hpp, the reference) on
// fresh random problems (the seed is printed on failure), and the CUDA dispatch's loud errors.
// GPU tests GTEST_SKIP() when no GPU is visible; the dispatch tests need none (launch_solve throws
// before it enqueues anything).
//
// Samples: with one iteration and no momentum the result is the best of the initial candidate,
// the samples and the elite mean, so a GPU that drew other samples (another index map, stream tag
// or clamp) would land elsewhere; 77 samples, more than a warp has lanes. The draws are equal up to
// the device's log/sin/cos ulps (kernels/common/philox.hpp's Box-Muller), so results are compared
// with the tolerance of tests/cuda/solvers_test.cpp (cuda/README.md): double abs 1e-9, rel 1e-8 on
// every candidate. Float (abs 1e-3 / rel 1e-3 on J, 5e-3 on controls and states): CEM's result is a
// discontinuous function of rounding (the argmin of the sample costs, the elite set), so a float
// sample-cost tie broken the other way on the GPU moves a candidate to another sample; at least
// 97% of the candidates must agree.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "common/allclose.hpp"
#include "cuda/device_info.h"
#include "gpu_test.hpp"
#include "cuda/solvers/solve.h"
#include "common/random_candidates.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace miso {
namespace {

using test::fresh_seed;
using test::random_candidates;

//! CEM options with a std a quarter of each control's range, so the samples move the candidates.
SolverOptions cem_options(const std::string& task, std::uint64_t seed) {
  const TaskShape sh = task_shape(task);
  std::vector<double> lb(sh.nu), ub(sh.nu);
  with_builtin_task(task, [&](auto t) {
    using T = decltype(t);
    T::template control_bounds<double>(typename T::Params{}, lb.data(), ub.data());
  });
  SolverOptions o = online_preset(task, Optimizer::Cem);
  o.cem.init_std.clear();
  for (int j = 0; j < sh.nu; ++j) o.cem.init_std.push_back(0.25 * (ub[j] - lb[j]));
  o.cem.seed = seed;
  return o;
}

template <class S>
test::Tol tol(bool traj) {
  if (std::is_same<S, double>::value) return test::Tol{1e-9, 1e-8};
  return traj ? test::Tol{5e-3, 5e-3} : test::Tol{1e-3, 1e-3};
}

//! Counts the candidates whose GPU controls, states and J agree with the CPU's within tol.
template <class S>
int agreeing(const SolveResult<S>& cpu, const SolveResult<S>& gpu) {
  const size_t n = static_cast<size_t>(cpu.B) * cpu.K, nu = static_cast<size_t>(cpu.H) * cpu.nu,
               nx = static_cast<size_t>(cpu.H + 1) * cpu.nx;
  int ok = 0;
  for (size_t i = 0; i < n; ++i) {
    const bool same_flags = cpu.iterations[i] == gpu.iterations[i] && cpu.diverged[i] == gpu.diverged[i];
    const bool c = test::allclose(gpu.controls.data() + i * nu, cpu.controls.data() + i * nu, nu, tol<S>(true)) &&
                   test::allclose(gpu.states.data() + i * nx, cpu.states.data() + i * nx, nx, tol<S>(true)) &&
                   test::allclose(&gpu.cost[i], &cpu.cost[i], 1, tol<S>(false));
    ok += same_flags && c;
  }
  return ok;
}

class CudaCem : public ::testing::TestWithParam<std::tuple<std::string, cuda::SolverImpl>> {};

TEST_P(CudaCem, SamplesEqualTheCpusOneIterationNoMomentum) {
  MISO_REQUIRE_GPU();
  const auto [task, impl] = GetParam();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const int B = 5, K = 8;
  const auto pb = sample_problems<double>(task, B, seed % 1000003);
  const auto cands = random_candidates<double>(task, B, K, seed);
  SolverOptions o = cem_options(task, seed);
  o.cem.iterations = 1;
  o.cem.momentum = 0;
  o.cem.samples = 77;
  o.cem.elite_fraction = 0.05;
  const auto cpu = solve<double>(pb, cands.data(), K, o, Mode::Multiple);
  const auto gpu = cuda::solve<double>(pb, cands.data(), K, o, Mode::Multiple, {}, impl);
  EXPECT_EQ(agreeing(cpu, gpu), B * K);
  EXPECT_EQ(gpu.selected, cpu.selected);
}

TEST_P(CudaCem, MatchesCpuSeveralIterations) {
  MISO_REQUIRE_GPU();
  const auto [task, impl] = GetParam();
  for (int B : {1, 7, 64}) {
    const std::uint64_t seed = fresh_seed();
    SCOPED_TRACE("B " + std::to_string(B) + ", seed " + std::to_string(seed));
    const int K = 32;
    SolverOptions o = cem_options(task, seed);
    o.cem.iterations = 3;
    o.cem.samples = 40;
    o.cem.momentum = 0.2;
    for (Mode mode : {Mode::Single, Mode::Multiple}) {
      const auto pbd = sample_problems<double>(task, B, seed % 1000003);
      const auto cd = random_candidates<double>(task, B, K, seed);
      const auto cpu_d = solve<double>(pbd, cd.data(), K, o, mode);
      const auto gpu_d = cuda::solve<double>(pbd, cd.data(), K, o, mode, {}, impl);
      EXPECT_EQ(agreeing(cpu_d, gpu_d), B * K) << "double, " << mode_name(mode);
      const auto pbf = sample_problems<float>(task, B, seed % 1000003);
      const auto cf = random_candidates<float>(task, B, K, seed);
      const auto cpu_f = solve<float>(pbf, cf.data(), K, o, mode);
      const auto gpu_f = cuda::solve<float>(pbf, cf.data(), K, o, mode, {}, impl);
      EXPECT_GE(agreeing(cpu_f, gpu_f), static_cast<int>(0.97 * B * K)) << "float, " << mode_name(mode);
      for (float v : gpu_f.controls) ASSERT_TRUE(std::isfinite(v));
      for (float v : gpu_f.states) ASSERT_TRUE(std::isfinite(v));
    }
  }
}

TEST_P(CudaCem, DivergedCandidatesAreDroppedNoNanLeaves) {
  MISO_REQUIRE_GPU();
  const auto [task, impl] = GetParam();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const int B = 4, K = 8;
  const auto pb = sample_problems<float>(task, B, seed % 1000003);
  auto cands = random_candidates<float>(task, B, K, seed);
  for (size_t i = 0; i < cands.size(); i += 7) cands[i] = 1e30f;  // some rollouts blow up
  SolverOptions o = cem_options(task, seed);
  const auto cpu = solve<float>(pb, cands.data(), K, o, Mode::Multiple);
  const auto gpu = cuda::solve<float>(pb, cands.data(), K, o, Mode::Multiple, {}, impl);
  for (float v : gpu.controls) ASSERT_TRUE(std::isfinite(v));
  for (float v : gpu.states) ASSERT_TRUE(std::isfinite(v));
  for (size_t i = 0; i < gpu.cost.size(); ++i) {
    EXPECT_EQ(std::isfinite(gpu.cost[i]), std::isfinite(cpu.cost[i])) << i;
    EXPECT_EQ(gpu.diverged[i], cpu.diverged[i]) << i;
  }
}

std::string param_name(const ::testing::TestParamInfo<CudaCem::ParamType>& info) {
  return std::get<0>(info.param) + "_" + cuda::solver_impl_name(std::get<1>(info.param));
}

INSTANTIATE_TEST_SUITE_P(EveryTask, CudaCem,
                         ::testing::Combine(::testing::Values("toy", "cartpole", "reacher", "driving"),
                                            ::testing::Values(cuda::SolverImpl::thread_per_candidate,
                                                              cuda::SolverImpl::warp_per_candidate)),
                         param_name);

// ---- the dispatch (no GPU needed) ---------------------------------------------------------------

TEST(CudaDispatch, SupportsReadsTheTableAndDefaultImplIsSupported) {
  for (const OptimizerInfo& r : optimizer_table()) {
    EXPECT_EQ(cuda::supports(r.id, cuda::SolverImpl::thread_per_candidate), r.cuda_thread) << r.name;
    EXPECT_EQ(cuda::supports(r.id, cuda::SolverImpl::warp_per_candidate), r.cuda_warp) << r.name;
    SolverOptions o = online_preset("reacher", r.id);
    for (long long n : {1LL, 100000LL}) EXPECT_TRUE(cuda::supports(r.id, cuda::default_impl(o, n))) << r.name;
  }
  EXPECT_FALSE(cuda::supports(static_cast<Optimizer>(99), cuda::SolverImpl::warp_per_candidate));
}

TEST(CudaDispatch, AnOptimizerOutsideTheTableFailsLoudly) {
  SolverOptions so = online_preset("toy", Optimizer::BoxDdp);
  so.optimizer = static_cast<Optimizer>(99);
  const TaskShape sh = task_shape("toy");
  const auto o = cuda::make_device_options(so, sh.nx, sh.nu, sh.horizon);
  for (auto impl : {cuda::SolverImpl::thread_per_candidate, cuda::SolverImpl::warp_per_candidate}) {
    try {
      cuda::launch_solve<float>("toy", cuda::SolveView<float>{}, o, Mode::Multiple, {}, impl, nullptr);
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      const std::string want = std::string("optimizer 'optimizer #99' is not implemented on the CUDA backend (") +
                               cuda::solver_impl_name(impl) + ")";
      EXPECT_EQ(std::string(e.what()), want);
    }
  }
}

TEST(CudaDispatch, CemOptionsReachTheDevicePod) {
  SolverOptions so = online_preset("driving", Optimizer::Cem);
  so.cem.samples = 30;
  so.cem.elite_fraction = 0.1;
  so.cem.init_std = {0.5, 0.25};
  so.cem.seed = 42;
  const auto o = cuda::make_device_options(so, 5, 2, 40);
  EXPECT_EQ(o.optimizer, static_cast<int>(Optimizer::Cem));
  EXPECT_EQ(o.cem.n_elite, 3);
  EXPECT_EQ(o.cem.samples, 30);
  EXPECT_EQ(o.cem.std0[0], 0.5);
  EXPECT_EQ(o.cem.std0[1], 0.25);
  EXPECT_EQ(o.cem.seed, 42u);
  so.cem.init_std.clear();
  EXPECT_EQ(cuda::make_device_options(so, 5, 2, 40).cem.std0[1], 0.031622776601683791);
  so.cem.momentum = 2;
  try {
    cuda::make_device_options(so, 5, 2, 40);
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cem momentum"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace miso
