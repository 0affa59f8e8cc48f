// The CUDA MPPI with one block per candidate (cuda/solvers/mppi_block.cuh) against the CPU MPPI
// (miso/solvers/mppi.hpp, the reference) on fresh random problems and candidates per run (the seed
// is printed on failure): every built-in task (H x NU odd and even, so noise runs start on both
// halves of a Philox pair), 256 / 1000 / 4096 samples, 1 and 2 updates, one candidate and a small
// batch, both modes; the dispatch rule (no GPU needed); no NaN leaves the kernel (outputs poisoned).
// GPU tests GTEST_SKIP() when no GPU is visible.
//
// Tolerances are those of the existing MPPI GPU parity (tests/cuda/solvers_test.cpp, cuda/README.md),
// |gpu - cpu| <= abs + rel * |cpu| per element: double abs 1e-9, rel 1e-8 on J, controls and states
// of every candidate (the draws differ only by the device's log/sin/cos ulps and the block's
// summation order of η and Σ w ε̃, ~1e-16 relative). Float: J abs 1e-3, rel 1e-3, controls and
// states abs 5e-3, rel 5e-3, on the candidates that are well conditioned in float (the CPU's float
// result agrees, within those bounds, with its double result and with its float result from
// candidates nudged by one ulp); the others are counted and printed, and at least half must be kept.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "common/allclose.hpp"
#include "cuda/common/buffer.h"
#include "cuda/common/check.h"
#include "cuda/solvers/mppi_block.h"
#include "cuda/solvers/solve.h"
#include "gpu_test.hpp"
#include "common/random_candidates.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace miso {
namespace {

using test::fresh_seed;
using test::random_candidates;

//! The task's online MPPI preset with `samples` samples and `updates` updates; wide: noise std a
//! quarter of the box and λ = 1, so many samples carry weight and the clamp acts often (the preset's
//! σ = 0.03 and λ = 1e-4 leave nearly all weight on one sample).
SolverOptions block_options(const std::string& task, int samples, int updates, bool wide, std::uint64_t seed) {
  SolverOptions o = online_preset(task, Optimizer::Mppi);
  o.mppi.samples = samples;
  o.mppi.updates = updates;
  o.mppi.seed = seed;
  if (wide) {
    const TaskShape sh = task_shape(task);
    std::vector<double> lb(sh.nu), ub(sh.nu);
    with_builtin_task(task, [&](auto t) {
      using T = decltype(t);
      T::template control_bounds<double>(typename T::Params{}, lb.data(), ub.data());
    });
    o.mppi.noise_sigma.clear();
    for (int j = 0; j < sh.nu; ++j) o.mppi.noise_sigma.push_back(0.25 * (ub[j] - lb[j]));
    o.mppi.lambda = 1.0;
  }
  return o;
}

template <class S>
ProblemBatch<double> as_double(const ProblemBatch<S>& pb) {
  ProblemBatch<double> d;
  d.task = pb.task; d.B = pb.B; d.ids = pb.ids;
  d.x0.assign(pb.x0.begin(), pb.x0.end());
  d.reference.assign(pb.reference.begin(), pb.reference.end());
  return d;
}

// ---- the rule (no GPU) ------------------------------------------------------------------------------

TEST(MppiBlockRule, ManySamplesAndFewCandidatesGetABlock) {
  using cuda::mppi_block_kernel_used;
  EXPECT_TRUE(mppi_block_kernel_used(256, 1, 4, 1, 100, sizeof(float)));
  EXPECT_TRUE(mppi_block_kernel_used(16384, 1024, 4, 1, 100, sizeof(float)));
  EXPECT_FALSE(mppi_block_kernel_used(255, 1, 4, 1, 100, sizeof(float))) << "too few samples for 256 threads";
  EXPECT_FALSE(mppi_block_kernel_used(2048, 1025, 4, 1, 100, sizeof(float))) << "enough candidates to fill the GPU by warps";
  EXPECT_FALSE(mppi_block_kernel_used(2048, 1, 4, 4, 1000, sizeof(double))) << "shared memory over 48 KiB";
  // The default version (solve.h) for such a launch is warp_per_candidate, which holds the block kernel.
  SolverOptions o = online_preset("reacher", Optimizer::Mppi);
  o.mppi.samples = 2048;
  EXPECT_EQ(cuda::default_impl(o, 1), cuda::SolverImpl::warp_per_candidate);
}

// ---- parity with the CPU ------------------------------------------------------------------------------

using Param = std::tuple<std::string, int /*samples*/>;
class CudaMppiBlock : public ::testing::TestWithParam<Param> {};

//! Every shape of one (task, samples): (B, K) in {(1, 1), (3, 2)}, both modes, 1 and 2 updates,
//! preset and wide noise; fn(seed, B, K, options, mode) compares one of them (fresh seed each).
template <class F>
void for_each_case(const std::string& task, int samples, F&& fn) {
  for (auto [B, K] : {std::pair<int, int>{1, 1}, {3, 2}})
    for (Mode mode : {Mode::Single, Mode::Multiple})
      for (int updates : {1, 2})
        for (bool wide : {false, true}) {
          const std::uint64_t seed = fresh_seed();
          SCOPED_TRACE(task + " samples " + std::to_string(samples) + " B " + std::to_string(B) + " K " + std::to_string(K) +
                       " " + mode_name(mode) + " updates " + std::to_string(updates) + (wide ? " wide" : " preset") +
                       " seed " + std::to_string(seed));
          ASSERT_TRUE(cuda::mppi_block_kernel_used(samples, mode == Mode::Single ? B : B * K, task_shape(task).nx,
                                                   task_shape(task).nu, task_shape(task).horizon, sizeof(double)))
              << "this case would not run the block kernel";
          fn(seed, B, K, block_options(task, samples, updates, wide, seed), mode);
        }
}

TEST_P(CudaMppiBlock, DoubleMatchesCpu) {
  MISO_REQUIRE_GPU();
  const auto [task, samples] = GetParam();
  const test::Tol t{1e-9, 1e-8};
  for_each_case(task, samples, [&](std::uint64_t seed, int B, int K, const SolverOptions& o, Mode mode) {
    const auto pb = sample_problems<double>(task, B, seed % 1000000007ull);
    const auto cands = random_candidates<double>(task, B, K, seed, 1.0);
    const auto cpu = solve<double>(pb, cands.data(), K, o, mode, {}, Backend::Cpu);
    const auto gpu = cuda::solve<double>(pb, cands.data(), K, o, mode, {});  // default version: the block kernel here
    EXPECT_EQ(gpu.iterations, cpu.iterations);
    EXPECT_EQ(gpu.diverged, cpu.diverged);
    EXPECT_EQ(gpu.selected, cpu.selected);
    EXPECT_TRUE(test::allclose(gpu.cost, cpu.cost, t)) << "costs";
    EXPECT_TRUE(test::allclose(gpu.controls, cpu.controls, t)) << "controls";
    EXPECT_TRUE(test::allclose(gpu.states, cpu.states, t)) << "states";
  });
}

TEST_P(CudaMppiBlock, FloatMatchesCpuOnWellConditionedCandidates) {
  MISO_REQUIRE_GPU();
  const auto [task, samples] = GetParam();
  const test::Tol tj{1e-3, 1e-3}, tt{5e-3, 5e-3};
  const TaskShape sh = task_shape(task);
  const size_t nu = static_cast<size_t>(sh.horizon) * sh.nu, nx = static_cast<size_t>(sh.horizon + 1) * sh.nx;
  int kept = 0, total = 0;
  for_each_case(task, samples, [&](std::uint64_t seed, int B, int K, const SolverOptions& o, Mode mode) {
    const auto pb = sample_problems<float>(task, B, seed % 1000000007ull);
    const auto cands = random_candidates<float>(task, B, K, seed, 1.0);
    const auto cpu = solve<float>(pb, cands.data(), K, o, mode, {}, Backend::Cpu);
    const auto gpu = cuda::solve<float>(pb, cands.data(), K, o, mode, {});
    const std::vector<double> cd(cands.begin(), cands.end());
    const auto cpu_d = solve<double>(as_double(pb), cd.data(), K, o, mode, {}, Backend::Cpu);
    std::vector<float> nudged = cands;
    for (auto& c : nudged) c = std::nextafter(c, std::numeric_limits<float>::infinity());
    const auto cpu_n = solve<float>(pb, nudged.data(), K, o, mode, {}, Backend::Cpu);
    EXPECT_EQ(gpu.diverged, cpu.diverged);
    auto same = [&](const SolveResult<float>& a, const auto& b, size_t i) {
      return test::allclose(a.controls.data() + i * nu, b.controls.data() + i * nu, nu, tt) &&
             test::allclose(a.states.data() + i * nx, b.states.data() + i * nx, nx, tt) &&
             test::allclose(&a.cost[i], &b.cost[i], 1, tj);
    };
    for (size_t i = 0; i < cpu.cost.size(); ++i) {
      ASSERT_TRUE(std::isfinite(gpu.cost[i])) << "candidate " << i;  // NaN or inf never passes
      if (cpu.iterations[i] == 0) continue;  // single mode: not the selected one, its initial rollout
      ++total;
      if (!(same(cpu, cpu_d, i) && same(cpu, cpu_n, i))) continue;  // ill-conditioned in float
      ++kept;
      EXPECT_TRUE(test::allclose(gpu.cost.data() + i, cpu.cost.data() + i, 1, tj)) << "cost of candidate " << i;
      EXPECT_TRUE(test::allclose(gpu.controls.data() + i * nu, cpu.controls.data() + i * nu, nu, tt)) << "controls of " << i;
      EXPECT_TRUE(test::allclose(gpu.states.data() + i * nx, cpu.states.data() + i * nx, nx, tt)) << "states of " << i;
    }
  });
  std::cout << "[mppi block] " << task << " samples " << samples << " float: " << kept << " of " << total
            << " refined candidates well conditioned and compared\n";
  EXPECT_GE(2 * kept, total) << "fewer than half the candidates were compared: the test would see little";
}

std::string param_name(const ::testing::TestParamInfo<Param>& info) {
  return std::get<0>(info.param) + "_samples" + std::to_string(std::get<1>(info.param));
}
INSTANTIATE_TEST_SUITE_P(EveryTask, CudaMppiBlock,
                         ::testing::Combine(::testing::Values("toy", "cartpole", "reacher", "driving"),
                                            ::testing::Values(256, 1000, 4096)),
                         param_name);

// Outputs poisoned with NaN (0xFF bytes) before the launch: every element is written and none is
// NaN, also where candidates lie far outside the box (their rollouts overflow and are dropped).
TEST(CudaMppiBlockOutputs, NoNanLeavesTheKernelAndEveryOutputIsWritten) {
  MISO_REQUIRE_GPU();
  for (const auto& task : builtin_task_names()) {
    SCOPED_TRACE(task);
    const std::uint64_t seed = fresh_seed();
    const TaskShape sh = task_shape(task);
    const int B = 3, K = 4, n = B * K, H = sh.horizon;
    const auto pb = sample_problems<float>(task, B, seed % 100000);
    auto cands = random_candidates<float>(task, B, K, seed, 1e30);
    const auto sane = random_candidates<float>(task, B, K, seed + 1, 1.0);
    for (int b = 0; b < B; ++b)  // candidate 0 stays sane so every problem has a finite one
      std::copy(sane.begin() + b * K * H * sh.nu, sane.begin() + (b * K + 1) * H * sh.nu, cands.begin() + b * K * H * sh.nu);
    std::vector<std::uint32_t> ids(B);
    for (int b = 0; b < B; ++b) ids[b] = b;
    const SolverOptions so = block_options(task, 512, 2, true, seed);
    ASSERT_TRUE(cuda::mppi_block_kernel_used(512, n, sh.nx, sh.nu, H, sizeof(float)));
    cuda::DeviceBuffer<float> x0(pb.x0.size()), ref(pb.reference.size()), c(cands.size()), u(cands.size()),
        x(static_cast<size_t>(n) * (H + 1) * sh.nx), cost(n), icost(n);
    cuda::DeviceBuffer<std::uint32_t> d_ids(B);
    cuda::DeviceBuffer<int> iters(n), sel(B);
    cuda::DeviceBuffer<std::uint8_t> div(n);
    cuda::DeviceBuffer<double> total(static_cast<size_t>(n) * so.mppi.samples);
    x0.upload(pb.x0.data(), pb.x0.size());
    ref.upload(pb.reference.data(), pb.reference.size());
    c.upload(cands.data(), cands.size());
    d_ids.upload(ids.data(), ids.size());
    cuda::SolveView<float> v;
    v.B = B; v.K = K; v.x0 = x0.data(); v.ref = ref.data(); v.ids = d_ids.data(); v.candidates = c.data();
    v.u = u.data(); v.x = x.data(); v.cost = cost.data(); v.initial_cost = icost.data(); v.iterations = iters.data();
    v.diverged = div.data(); v.selected = sel.data(); v.mppi_total = total.data();
    for (Mode mode : {Mode::Single, Mode::Multiple}) {
      for (auto* b : {&u, &x, &cost, &icost}) b->fill_bytes(0xFF);
      iters.fill_bytes(0xFF);
      div.fill_bytes(0xFF);
      sel.fill_bytes(0xFF);
      cuda::launch_solve<float>(task, v, cuda::make_device_options(so, sh.nx, sh.nu, H), mode, {},
                                cuda::SolverImpl::warp_per_candidate, nullptr);
      MISO_CUDA_CHECK(cudaDeviceSynchronize());
      for (float f : u.to_host()) ASSERT_TRUE(std::isfinite(f));
      for (float f : x.to_host()) ASSERT_TRUE(std::isfinite(f));
      for (float f : cost.to_host()) ASSERT_FALSE(std::isnan(f));
      for (float f : icost.to_host()) ASSERT_FALSE(std::isnan(f));
      for (std::uint8_t d : div.to_host()) ASSERT_LE(d, 1);
      for (int it : iters.to_host()) ASSERT_GE(it, 0);
      for (int s : sel.to_host()) ASSERT_TRUE(s >= 0 && s < K);
    }
  }
}

}  // namespace
}  // namespace miso
