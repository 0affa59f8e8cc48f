// The CUDA solve (cuda/solvers/) against the CPU solve (miso/solvers/solve_task.hpp, the reference) on
// fresh random problems and candidates per run (the seed is printed on failure): every optimizer,
// every kernel version, B in {1, 7, 256}, K in {1, 32}, both modes, float and double; the
// warm-start guarantee on 10 000 instances per task on the GPU; no NaN leaves a kernel (outputs
// poisoned first); Backend::Cuda through miso::solve. GTEST_SKIP() when no GPU is visible.
//
// Tolerance |gpu - cpu| <= abs + rel * |cpu|, per candidate, on J, controls and states:
//   double: abs 1e-9, rel 1e-8 (the differences are the device's sin/cos/tan/exp/log ulps and the
//           summation order of the small matrix products, ~1e-16 relative per operation); box-DDP
//           abs 1e-7, rel 1e-6 (its box QP's 1e-11 regularization amplifies them: measured 6.5e-9
//           absolute on controls, H100, 2026-12-14);
//   float:  J abs 1e-3, rel 1e-3; controls and states abs 5e-3, rel 5e-3 (measured worst 3.1e-3 on
//           driving iLQR controls), on every candidate that is well conditioned at float precision:
//           its CPU float result is unchanged (within the bound) when the initial candidates move by
//           one float ulp, and agrees with the CPU double result.
// Box-DDP in float: box-DDP's result is a discontinuous function of rounding (exact-equality
// active-set tests in the box QP, clamps, the Armijo and line-search accept/reject), so two float
// evaluations of the same algorithm can end far apart. Measured on the host, one CPU, both builds
// without FMA contraction: the device code compiled for the host (tests/cuda/port_on_host.hpp)
// vs the Eigen CPU solver, which differ only in the summation order of 4x4..6x6 products, gave
// J differing by more than 1e-3 relative on 3-6 of 8192 cart-pole candidates (B=256, K=32, 2
// iterations; worst 56%) and 23-58 of 2048 reacher / driving candidates (1 iteration; worst 38%),
// 2026-12-14. So it is not the GPU, nor FMA (the solver units build with -fmad=false), and no
// bound makes a pointwise float comparison pass. The rule here: a refined GPU candidate should
// equal (within the float tolerance above) the result of at least one float evaluation of the
// reference: the CPU, the device code on the host, the CPU from one-ulp-nudged inputs, or the
// double CPU. The GPU is itself one more float evaluation and lands on a branch of its own on a
// few candidates (H100, 2026-12-14: 1 of 8192 cart-pole, 1-2 of 224 reacher / driving), so the
// bound is on their count: at most the number of candidates on which the device code on the host
// and the Eigen CPU disagree on the same inputs (live, same tolerance), + 2 for counting noise.
// The same holds in double at the oracle budget (more iterations: H100, cart-pole 1 of 224 moved
// J by 0.1%; on the host the device code vs Eigen, 1 in ~3000 at 5 iterations), compared the same
// way. In double at the online budget box-DDP is compared pointwise (1e-6) on every candidate.
// Box-DDP on the two-control tasks (reacher, driving) is compared after one iteration: there the
// second iterate is discontinuous in 1e-16 perturbations of the first one's gains (measured on the
// host: Eigen's and this port's summation orders alone moved J by 10% on 29 of 224 candidates).
// Iteration counts and dropped/diverged flags must be equal; Λ's selected cost within the same bound.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "cuda/port_on_host.hpp"  // first: defines MISO_DEV for the host
#include "common/allclose.hpp"
#include "cuda/common/buffer.h"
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

//! Bounds on J (cost) and on controls / states (traj); see the file comment.
template <class S>
test::Tol tol(Optimizer opt = Optimizer::Ilqr, bool traj = false) {
  if (std::is_same<S, double>::value) return opt == Optimizer::BoxDdp ? test::Tol{1e-7, 1e-6} : test::Tol{1e-9, 1e-8};
  return traj ? test::Tol{5e-3, 5e-3} : test::Tol{1e-3, 1e-3};
}

//! Largest |a - e| / (1 + |e|), for the log (what the bound above is up against).
template <class S>
double worst_rel(const std::vector<S>& a, const std::vector<S>& e) {
  double w = 0;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::isfinite(double(e[i]))) w = std::max(w, std::fabs(double(a[i]) - double(e[i])) / (1 + std::fabs(double(e[i]))));
  return w;
}

template <class S>
void expect_parity(const std::string& task, Optimizer opt, cuda::SolverImpl impl, int B, int K, Mode mode, bool oracle) {
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const auto pb = sample_problems<S>(task, B, seed % 1000000007ull);
  const auto cands = random_candidates<S>(task, B, K, seed);
  SolverOptions o = oracle ? oracle_preset(task, opt) : online_preset(task, opt);
  o.mppi.seed = seed;
  if (opt == Optimizer::BoxDdp && task_shape(task).nu > 1) o.boxddp.iterations = 1;  // see the file comment
  const auto cpu = solve<S>(pb, cands.data(), K, o, mode, {}, Backend::Cpu);
  const auto gpu = cuda::solve<S>(pb, cands.data(), K, o, mode, {}, impl);
  const test::Tol t = tol<S>(opt), tt = tol<S>(opt, true);
  const TaskShape sh = task_shape(task);
  const size_t n = static_cast<size_t>(B) * K, nu = static_cast<size_t>(sh.horizon) * sh.nu,
               nx = static_cast<size_t>(sh.horizon + 1) * sh.nx;
  // Which candidates are compared: all in double; in float those the CPU solves alike in float and double.
  std::vector<char> keep(n, 1);
  int ill = 0;
  constexpr bool is_float = !std::is_same<S, double>::value;
  // Box-DDP in float, and in double at the oracle budget (more iterations): compared by paths.
  const bool by_paths = opt == Optimizer::BoxDdp && (is_float || oracle);
  int direct = 0, via_port = 0, via_other = 0, no_match = 0, cpu_disagree = 0;
  if (by_paths) {
    // Each GPU result should be one that some float evaluation of the reference algorithm produces
    // (see the file comment): the CPU (Eigen), the device code run on the host, the CPU from inputs
    // nudged by one ulp, or (float) the double result. Those that match none are counted against
    // how often two CPU evaluations (Eigen, the device code on the host) disagree on the same inputs.
    ProblemBatch<double> pbd;
    pbd.task = pb.task; pbd.B = pb.B; pbd.ids = pb.ids;
    pbd.x0.assign(pb.x0.begin(), pb.x0.end());
    pbd.reference.assign(pb.reference.begin(), pb.reference.end());
    const std::vector<double> cd(cands.begin(), cands.end());
    const auto cpu_d = solve<double>(pbd, cd.data(), K, o, mode, {}, Backend::Cpu);
    std::vector<S> nudged = cands;
    for (auto& c : nudged) c = std::nextafter(c, std::numeric_limits<S>::infinity());
    const auto cpu_n = solve<S>(pb, nudged.data(), K, o, mode, {}, Backend::Cpu);
    const auto port = test::port_boxddp<S>(pb, cands.data(), K, o);
    auto close = [&](size_t i, const S* ua, const S* xa, S Ja, const auto* ub, const auto* xb, double Jb) {
      std::vector<S> ue(ub + i * nu, ub + (i + 1) * nu), xe(xb + i * nx, xb + (i + 1) * nx);
      const S je = S(Jb);
      return test::allclose(ua + i * nu, ue.data(), nu, tt) && test::allclose(xa + i * nx, xe.data(), nx, tt) &&
             test::allclose(&Ja, &je, 1, t);
    };
    auto same = [&](size_t i, const auto* ub, const auto* xb, double Jb) {
      return close(i, gpu.controls.data(), gpu.states.data(), gpu.cost[i], ub, xb, Jb);
    };
    for (size_t i = 0; i < n; ++i) {
      if (gpu.iterations[i] == 0 || gpu.diverged[i]) continue;  // not refined: the initial rollout, compared below
      keep[i] = 0;
      cpu_disagree += !close(i, port.u.data(), port.x.data(), port.cost[i], cpu.controls.data(), cpu.states.data(), cpu.cost[i]);
      if (same(i, cpu.controls.data(), cpu.states.data(), cpu.cost[i])) { ++direct; continue; }
      const bool p = same(i, port.u.data(), port.x.data(), port.cost[i]);
      const bool other = same(i, cpu_n.controls.data(), cpu_n.states.data(), cpu_n.cost[i]) ||
                         (is_float && same(i, cpu_d.controls.data(), cpu_d.states.data(), cpu_d.cost[i]));
      if (p) ++via_port;
      else if (other) ++via_other;
      else {
        ++no_match;
        std::cout << "[parity] candidate " << i << " matches no CPU evaluation: GPU J " << gpu.cost[i] << ", CPU "
                  << cpu.cost[i] << ", device code on the host " << port.cost[i] << ", nudged CPU " << cpu_n.cost[i]
                  << ", double " << cpu_d.cost[i] << "\n";
      }
    }
    // The bound: the GPU is a third float evaluation, so it may take its own branch about as often
    // as the device code on the host takes one away from Eigen; +2 for counting noise at small n.
    EXPECT_LE(no_match, cpu_disagree + 2) << "GPU results that match no CPU evaluation of the reference";
    ill = via_port + via_other + no_match;
  } else if (!std::is_same<S, double>::value) {
    ProblemBatch<double> pbd;
    pbd.task = pb.task; pbd.B = pb.B; pbd.ids = pb.ids;
    pbd.x0.assign(pb.x0.begin(), pb.x0.end());
    pbd.reference.assign(pb.reference.begin(), pb.reference.end());
    const std::vector<double> cd(cands.begin(), cands.end());
    const auto cpu_d = solve<double>(pbd, cd.data(), K, o, mode, {}, Backend::Cpu);
    std::vector<S> nudged = cands;  // one ulp towards +inf
    for (auto& c : nudged) c = std::nextafter(c, std::numeric_limits<S>::infinity());
    const auto cpu_n = solve<S>(pb, nudged.data(), K, o, mode, {}, Backend::Cpu);
    auto same = [&](const SolveResult<S>& a, const auto& b, size_t i) {
      return test::allclose(a.controls.data() + i * nu, b.controls.data() + i * nu, nu, tt) &&
             test::allclose(a.states.data() + i * nx, b.states.data() + i * nx, nx, tt) &&
             test::allclose(&a.cost[i], &b.cost[i], 1, t);
    };
    for (size_t i = 0; i < n; ++i)
      if (!(same(cpu, cpu_d, i) && same(cpu, cpu_n, i)) && cpu.iterations[i] > 0) { keep[i] = 0; ++ill; }
  }
  ASSERT_EQ(gpu.diverged, cpu.diverged);
  if (!is_float && !by_paths) { ASSERT_EQ(gpu.iterations, cpu.iterations); }
  EXPECT_TRUE(test::allclose(gpu.initial_cost, cpu.initial_cost, t)) << "initial costs";
  auto pick = [&](const std::vector<S>& a, size_t per) {
    std::vector<S> v;
    for (size_t i = 0; i < n; ++i)
      if (keep[i]) v.insert(v.end(), a.begin() + i * per, a.begin() + (i + 1) * per);
    return v;
  };
  EXPECT_TRUE(test::allclose(pick(gpu.cost, 1), pick(cpu.cost, 1), t)) << "costs";
  EXPECT_TRUE(test::allclose(pick(gpu.controls, nu), pick(cpu.controls, nu), tt)) << "controls";
  EXPECT_TRUE(test::allclose(pick(gpu.states, nx), pick(cpu.states, nx), tt)) << "states";
  std::vector<S> gsel, csel;
  for (int b = 0; b < B; ++b) {
    bool all_kept = true;
    for (int k = 0; k < K; ++k) all_kept = all_kept && keep[static_cast<size_t>(b) * K + k];
    if (all_kept) { gsel.push_back(gpu.selected_cost(b)); csel.push_back(cpu.selected_cost(b)); }
  }
  if (!by_paths) { EXPECT_TRUE(test::allclose(gsel, csel, t)) << "selected costs"; }
  std::cout << "[parity] " << task << " " << optimizer_name(opt) << " " << cuda::solver_impl_name(impl) << " B=" << B
            << " K=" << K << " " << mode_name(mode) << (std::is_same<S, double>::value ? " double" : " float")
            << " worst rel: cost " << worst_rel(gpu.cost, cpu.cost) << " controls " << worst_rel(gpu.controls, cpu.controls)
            << " states " << worst_rel(gpu.states, cpu.states) << "; ill-conditioned in float (not compared): " << ill
            << " of " << n;
  if (by_paths)
    std::cout << " (refined: " << direct << " equal to the CPU, " << via_port << " to the device code on the host only, "
              << via_other << " to the nudged or double CPU only, " << no_match << " to none; the device code on the host and the CPU disagree on "
              << cpu_disagree << ")";
  std::cout << "\n";
}

using ParityParam = std::tuple<std::string, Optimizer, cuda::SolverImpl, int, int, Mode>;
class CudaSolveParity : public ::testing::TestWithParam<ParityParam> {};

TEST_P(CudaSolveParity, FloatMatchesCpu) {
  MISO_REQUIRE_GPU();
  const auto [task, opt, impl, B, K, mode] = GetParam();
  expect_parity<float>(task, opt, impl, B, K, mode, false);
}
TEST_P(CudaSolveParity, DoubleMatchesCpu) {
  MISO_REQUIRE_GPU();
  const auto [task, opt, impl, B, K, mode] = GetParam();
  expect_parity<double>(task, opt, impl, B, K, mode, false);
}
TEST_P(CudaSolveParity, DoubleMatchesCpuOracleBudget) {
  MISO_REQUIRE_GPU();
  const auto [task, opt, impl, B, K, mode] = GetParam();
  if (B > 7) GTEST_SKIP() << "oracle budgets at small B only (CPU time)";
  expect_parity<double>(task, opt, impl, B, K, mode, true);
}

std::string parity_name(const ::testing::TestParamInfo<ParityParam>& info) {
  std::string n = std::get<0>(info.param) + "_" + optimizer_name(std::get<1>(info.param)) + "_" +
                  cuda::solver_impl_name(std::get<2>(info.param)) + "_B" + std::to_string(std::get<3>(info.param)) + "_K" +
                  std::to_string(std::get<4>(info.param)) + "_" + mode_name(std::get<5>(info.param));
  for (auto& c : n) if (c == '-') c = '_';
  return n;
}

// The paper's pairs at every size.
INSTANTIATE_TEST_SUITE_P(CartpoleBoxDdp, CudaSolveParity,
                         ::testing::Combine(::testing::Values("cartpole"), ::testing::Values(Optimizer::BoxDdp),
                                            ::testing::Values(cuda::SolverImpl::thread_per_candidate,
                                                              cuda::SolverImpl::warp_per_candidate),
                                            ::testing::Values(1, 7, 256), ::testing::Values(1, 32),
                                            ::testing::Values(Mode::Single, Mode::Multiple)), parity_name);
INSTANTIATE_TEST_SUITE_P(ReacherMppi, CudaSolveParity,
                         ::testing::Combine(::testing::Values("reacher"), ::testing::Values(Optimizer::Mppi),
                                            ::testing::Values(cuda::SolverImpl::thread_per_candidate,
                                                              cuda::SolverImpl::warp_per_candidate),
                                            ::testing::Values(1, 7, 256), ::testing::Values(1, 32),
                                            ::testing::Values(Mode::Single, Mode::Multiple)), parity_name);
INSTANTIATE_TEST_SUITE_P(DrivingIlqr, CudaSolveParity,
                         ::testing::Combine(::testing::Values("driving"), ::testing::Values(Optimizer::Ilqr),
                                            ::testing::Values(cuda::SolverImpl::thread_per_candidate,
                                                              cuda::SolverImpl::warp_per_candidate),
                                            ::testing::Values(1, 7, 256), ::testing::Values(1, 32),
                                            ::testing::Values(Mode::Single, Mode::Multiple)), parity_name);
// Every optimizer on every task (users try other pairs), one size.
INSTANTIATE_TEST_SUITE_P(EveryPair, CudaSolveParity,
                         ::testing::Combine(::testing::Values("toy", "cartpole", "reacher", "driving"),
                                            ::testing::Values(Optimizer::BoxDdp, Optimizer::Mppi, Optimizer::Ilqr),
                                            ::testing::Values(cuda::SolverImpl::thread_per_candidate),
                                            ::testing::Values(7), ::testing::Values(32),
                                            ::testing::Values(Mode::Multiple)), parity_name);
INSTANTIATE_TEST_SUITE_P(EveryTaskWarp, CudaSolveParity,
                         ::testing::Combine(::testing::Values("toy", "cartpole", "reacher", "driving"),
                                            ::testing::Values(Optimizer::BoxDdp, Optimizer::Mppi, Optimizer::Ilqr),
                                            ::testing::Values(cuda::SolverImpl::warp_per_candidate),
                                            ::testing::Values(7), ::testing::Values(32),
                                            ::testing::Values(Mode::Multiple)), parity_name);

// box-DDP's warp version computes every element on one lane in the thread version's order (and the
// units are built without contraction), so the two versions agree bit for bit, float and double,
// on every task: a difference is a bug in the lane split or a race, not rounding.
template <class S>
void expect_boxddp_warp_equals_thread(const std::string& task, Mode mode) {
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE(task + " " + mode_name(mode) + (std::is_same<S, double>::value ? " double" : " float") + " seed " +
               std::to_string(seed));
  const int B = 37, K = 16;
  const auto pb = sample_problems<S>(task, B, seed % 1000000007ull);
  const auto cands = random_candidates<S>(task, B, K, seed);
  SolverOptions o = online_preset(task, Optimizer::BoxDdp);
  o.boxddp.iterations = 3;
  o.boxddp.max_linesearch_iter = 3;  // the line search's backtracking path too
  const auto th = cuda::solve<S>(pb, cands.data(), K, o, mode, {}, cuda::SolverImpl::thread_per_candidate);
  const auto wa = cuda::solve<S>(pb, cands.data(), K, o, mode, {}, cuda::SolverImpl::warp_per_candidate);
  auto bits_equal = [](const std::vector<S>& a, const std::vector<S>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(S)) == 0;
  };
  EXPECT_TRUE(bits_equal(wa.controls, th.controls)) << "controls";
  EXPECT_TRUE(bits_equal(wa.states, th.states)) << "states";
  EXPECT_TRUE(bits_equal(wa.cost, th.cost)) << "costs";
  EXPECT_EQ(wa.iterations, th.iterations);
  EXPECT_EQ(wa.diverged, th.diverged);
  EXPECT_EQ(wa.selected, th.selected);
}
TEST(CudaSolve, BoxDdpWarpEqualsThreadBitForBit) {
  MISO_REQUIRE_GPU();
  for (const auto& task : builtin_task_names())
    for (Mode mode : {Mode::Single, Mode::Multiple}) {
      expect_boxddp_warp_equals_thread<float>(task, mode);
      expect_boxddp_warp_equals_thread<double>(task, mode);
    }
}

// MPPI noise parity with more samples than a warp has lanes (lanes take several samples each).
TEST(CudaSolve, MppiManySamplesBothImplsMatchCpu) {
  MISO_REQUIRE_GPU();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const std::string task = "reacher";
  const int B = 5, K = 4;
  const auto pb = sample_problems<double>(task, B, seed % 1000);
  const auto cands = random_candidates<double>(task, B, K, seed);
  SolverOptions o = online_preset(task, Optimizer::Mppi);
  o.mppi.samples = 77;
  o.mppi.updates = 3;
  o.mppi.seed = seed;
  const auto cpu = solve<double>(pb, cands.data(), K, o, Mode::Multiple);
  for (auto impl : {cuda::SolverImpl::thread_per_candidate, cuda::SolverImpl::warp_per_candidate}) {
    const auto gpu = cuda::solve<double>(pb, cands.data(), K, o, Mode::Multiple, {}, impl);
    EXPECT_TRUE(test::allclose(gpu.controls, cpu.controls, tol<double>())) << cuda::solver_impl_name(impl);
    EXPECT_TRUE(test::allclose(gpu.cost, cpu.cost, tol<double>())) << cuda::solver_impl_name(impl);
  }
}

// The guarantee on the GPU (as tests/host/core/solve_test.cpp on the CPU): warm start among the
// candidates -> selected cost <= the warm start's, 10 000 instances per task, both modes.
class CudaGuarantee : public ::testing::TestWithParam<std::tuple<std::string, Optimizer, Mode>> {};
TEST_P(CudaGuarantee, WarmStartGuaranteeOnTenThousandInstances) {
  MISO_REQUIRE_GPU();
  const auto [task, opt, mode] = GetParam();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const int B = 10000, K = 8;  // candidate 0 plays the warm start; it is an ordinary candidate to the solver
  const auto pb = sample_problems<float>(task, B, seed % 1000000007ull);
  const auto cands = random_candidates<float>(task, B, K, seed);
  SolverOptions o = online_preset(task, opt);
  o.mppi.seed = seed;
  const auto r = cuda::solve<float>(pb, cands.data(), K, o, mode);
  int violations = 0;
  for (int b = 0; b < B; ++b) {
    const size_t ws = static_cast<size_t>(b) * K, sel = ws + r.selected[b];
    for (int k = 0; k < K; ++k) ASSERT_FALSE(std::isnan(r.cost[ws + k])) << "problem " << b;
    if (mode == Mode::Single) violations += r.initial_cost[sel] > r.initial_cost[ws];
    else violations += r.cost[sel] > r.cost[ws];
  }
  EXPECT_EQ(violations, 0);
  for (float v : r.controls) ASSERT_TRUE(std::isfinite(v));
  for (float v : r.states) ASSERT_TRUE(std::isfinite(v));
}
INSTANTIATE_TEST_SUITE_P(PaperPairs, CudaGuarantee,
                         ::testing::Values(std::make_tuple("cartpole", Optimizer::BoxDdp, Mode::Single),
                                           std::make_tuple("cartpole", Optimizer::BoxDdp, Mode::Multiple),
                                           std::make_tuple("reacher", Optimizer::Mppi, Mode::Single),
                                           std::make_tuple("reacher", Optimizer::Mppi, Mode::Multiple),
                                           std::make_tuple("driving", Optimizer::Ilqr, Mode::Single),
                                           std::make_tuple("driving", Optimizer::Ilqr, Mode::Multiple),
                                           std::make_tuple("toy", Optimizer::BoxDdp, Mode::Single),
                                           std::make_tuple("toy", Optimizer::BoxDdp, Mode::Multiple)));

// Outputs poisoned with NaN (0xFF bytes) before the launch: every element is written and none is
// NaN, also for candidates whose rollouts blow up (huge controls) and must be dropped.
TEST(CudaSolve, NoNanLeavesAKernelAndEveryOutputIsWritten) {
  MISO_REQUIRE_GPU();
  for (const auto& task : builtin_task_names())
    for (Optimizer opt : {Optimizer::BoxDdp, Optimizer::Mppi, Optimizer::Ilqr})
      for (auto impl : {cuda::SolverImpl::thread_per_candidate, cuda::SolverImpl::warp_per_candidate}) {
        if (!cuda::supports(opt, impl)) continue;
        SCOPED_TRACE(task + " " + optimizer_name(opt) + " " + cuda::solver_impl_name(impl));
        const std::uint64_t seed = fresh_seed();
        const TaskShape sh = task_shape(task);
        const int B = 9, K = 6, n = B * K, H = sh.horizon;
        const auto pb = sample_problems<float>(task, B, seed % 100000);
        auto cands = random_candidates<float>(task, B, K, seed, 1e30);  // far outside the box: some rollouts overflow
        const auto sane = random_candidates<float>(task, B, K, seed + 1);
        for (int b = 0; b < B; ++b)  // candidate 0 stays sane so every problem has a finite one
          std::copy(sane.begin() + b * K * H * sh.nu, sane.begin() + (b * K + 1) * H * sh.nu, cands.begin() + b * K * H * sh.nu);
        std::vector<std::uint32_t> ids(B);
        for (int b = 0; b < B; ++b) ids[b] = b;
        cuda::DeviceBuffer<float> x0(pb.x0.size()), ref(pb.reference.size()), c(cands.size()), u(cands.size()),
            x(static_cast<size_t>(n) * (H + 1) * sh.nx), cost(n), icost(n);
        cuda::DeviceBuffer<std::uint32_t> d_ids(B);
        cuda::DeviceBuffer<int> iters(n), sel(B);
        cuda::DeviceBuffer<std::uint8_t> div(n);
        const SolverOptions so = online_preset(task, opt);
        cuda::DeviceBuffer<double> total(static_cast<size_t>(n) * so.mppi.samples);
        x0.upload(pb.x0.data(), pb.x0.size());
        ref.upload(pb.reference.data(), pb.reference.size());
        c.upload(cands.data(), cands.size());
        d_ids.upload(ids.data(), ids.size());
        for (auto* b : {&u, &x, &cost, &icost}) b->fill_bytes(0xFF);
        iters.fill_bytes(0xFF);
        div.fill_bytes(0xFF);
        sel.fill_bytes(0xFF);
        cuda::SolveView<float> v;
        v.B = B; v.K = K; v.x0 = x0.data(); v.ref = ref.data(); v.ids = d_ids.data(); v.candidates = c.data();
        v.u = u.data(); v.x = x.data(); v.cost = cost.data(); v.initial_cost = icost.data(); v.iterations = iters.data();
        v.diverged = div.data(); v.selected = sel.data(); v.mppi_total = total.data();
        for (Mode mode : {Mode::Single, Mode::Multiple}) {
          cuda::launch_solve<float>(task, v, cuda::make_device_options(so, sh.nx, sh.nu, H), mode, {}, impl, nullptr);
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

TEST(CudaSolve, BackendCudaThroughMisoSolve) {
  MISO_REQUIRE_GPU();
  const std::string task = "driving";
  const int B = 3, K = 4;
  const auto pb = sample_problems<float>(task, B, 7);
  const auto cands = random_candidates<float>(task, B, K, 7);
  const SolverOptions o = online_preset(task, Optimizer::Ilqr);
  cuda::register_backend();
  const auto viaApi = solve<float>(pb, cands.data(), K, o, Mode::Multiple, {}, Backend::Cuda);
  const auto direct = cuda::solve<float>(pb, cands.data(), K, o, Mode::Multiple);
  EXPECT_EQ(std::memcmp(viaApi.controls.data(), direct.controls.data(), direct.controls.size() * sizeof(float)), 0);
  Selection<float> custom;
  custom.kind = Selection<float>::Kind::Custom;
  custom.score = [](const CandidateView<float>& c) { return c.cost; };
  EXPECT_THROW(solve<float>(pb, cands.data(), K, o, Mode::Multiple, custom, Backend::Cuda), Error);
}

TEST(CudaSolve, BadOptionsThrowNamingTheField) {
  const std::string task = "driving";
  SolverOptions o = online_preset(task, Optimizer::Ilqr);
  o.ilqr.state_trust_region = {1, 2};
  try {
    cuda::make_device_options(o, 5, 2, 40);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("state_trust_region"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace miso
