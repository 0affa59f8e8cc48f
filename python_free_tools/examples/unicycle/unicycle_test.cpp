// The example task's own tests: its derivatives against central differences (double), its sampler,
// its registration, and a solve through the public API with the obstacle-violation selection.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "kernels/tasks/violation.hpp"
#include "miso/error.hpp"
#include "miso/solve.hpp"
#include "miso/sampling.hpp"
#include "miso/task_registry.hpp"
#include "register_unicycle.hpp"
#include "unicycle_task.hpp"

#if defined(UNICYCLE_HAS_CUDA)
#include "cuda/device_info.h"
#endif

namespace {

using unicycle::UnicycleTask;
constexpr int NX = UnicycleTask::NX, NU = UnicycleTask::NU, H = UnicycleTask::H;

class Unicycle : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!miso::has_task("unicycle")) unicycle::register_unicycle_task();
  }
};

// A random state near the obstacle (so the penalty is active about half the time) and an
// interior control (the clamp's kink is not differentiable).
void random_point(std::mt19937_64& g, double* x, double* u) {
  std::uniform_real_distribution<double> U(-1, 1);
  x[3] = 2 + U(g); x[4] = U(g);
  x[0] = x[3] + 0.6 * U(g); x[1] = x[4] + 0.6 * U(g); x[2] = 3 * U(g);
  u[0] = 0.75 + 0.6 * U(g); u[1] = 1.2 * U(g);
}

TEST_F(Unicycle, StepJacobiansMatchCentralDifferences) {
  const UnicycleTask::Params p{};
  std::mt19937_64 g(std::random_device{}());
  for (int trial = 0; trial < 200; ++trial) {
    double x[NX], u[NU], A[NX * NX], B[NX * NU];
    random_point(g, x, u);
    UnicycleTask::step_jacobians<double>(p, x, u, A, B);
    const double h = 1e-6;
    for (int j = 0; j < NX + NU; ++j) {
      double xp[NX], xm[NX], up[NU], um[NU], fp[NX], fm[NX];
      std::copy(x, x + NX, xp); std::copy(x, x + NX, xm); std::copy(u, u + NU, up); std::copy(u, u + NU, um);
      if (j < NX) { xp[j] += h; xm[j] -= h; } else { up[j - NX] += h; um[j - NX] -= h; }
      UnicycleTask::step<double>(p, xp, up, fp, nullptr);
      UnicycleTask::step<double>(p, xm, um, fm, nullptr);
      for (int i = 0; i < NX; ++i) {
        const double fd = (fp[i] - fm[i]) / (2 * h), an = j < NX ? A[i * NX + j] : B[i * NU + j - NX];
        ASSERT_NEAR(an, fd, 1e-7 * (1 + std::abs(fd))) << "d x'[" << i << "] / d " << (j < NX ? "x" : "u") << "[" << j % NX << "]";
      }
    }
  }
}

TEST_F(Unicycle, CostGradientsMatchCentralDifferences) {
  const UnicycleTask::Params p{};
  std::mt19937_64 g(std::random_device{}());
  const double ref[NX] = {4, 0.3, 0, 0, 0};
  int active = 0;
  for (int trial = 0; trial < 200; ++trial) {
    double x[NX], u[NU], lx[NX], lu[NU], lxx[NX * NX], luu[NU * NU], lux[NU * NX], tx[NX], txx[NX * NX];
    random_point(g, x, u);
    active += UnicycleTask::obstacle_penalty<double>(p, x) > 0;
    UnicycleTask::stage_cost_derivatives<double>(p, 0, x, u, ref, lx, lu, lxx, luu, lux);
    UnicycleTask::terminal_cost_derivatives<double>(p, x, ref, tx, txx);
    const double h = 1e-6;
    for (int j = 0; j < NX + NU; ++j) {
      double xp[NX], xm[NX], up[NU], um[NU];
      std::copy(x, x + NX, xp); std::copy(x, x + NX, xm); std::copy(u, u + NU, up); std::copy(u, u + NU, um);
      if (j < NX) { xp[j] += h; xm[j] -= h; } else { up[j - NX] += h; um[j - NX] -= h; }
      const double fd = (UnicycleTask::stage_cost<double>(p, 0, xp, up, ref) - UnicycleTask::stage_cost<double>(p, 0, xm, um, ref)) / (2 * h);
      const double an = j < NX ? lx[j] : lu[j - NX];
      ASSERT_NEAR(an, fd, 1e-6 * (1 + std::abs(fd))) << "stage gradient " << j;
      if (j < NX) {
        const double fdt = (UnicycleTask::terminal_cost<double>(p, xp, ref) - UnicycleTask::terminal_cost<double>(p, xm, ref)) / (2 * h);
        ASSERT_NEAR(tx[j], fdt, 1e-6 * (1 + std::abs(fdt))) << "terminal gradient " << j;
      }
    }
    // the Gauss-Newton Hessian model is positive semi-definite: v^T lxx v >= 0 for random v
    for (int k = 0; k < 10; ++k) {
      double v[NX], q = 0;
      for (double& vi : v) vi = std::normal_distribution<double>()(g);
      for (int a = 0; a < NX; ++a)
        for (int b = 0; b < NX; ++b) q += v[a] * lxx[a * NX + b] * v[b];
      ASSERT_GE(q, -1e-12);
    }
  }
  EXPECT_GT(active, 20) << "too few samples exercised the obstacle penalty";
}

TEST_F(Unicycle, RegistryServesTheTask) {
  const miso::TaskEntry& e = miso::find_task("unicycle");
  EXPECT_EQ(e.shape.nx, NX);
  EXPECT_EQ(e.shape.nu, NU);
  EXPECT_EQ(e.shape.horizon, H);
  EXPECT_TRUE(e.is_angle[2]);
  EXPECT_FALSE(e.is_angle[0]);
  EXPECT_EQ(miso::default_optimizer("unicycle"), miso::Optimizer::BoxDdp);
  try {
    unicycle::register_unicycle_task();
    FAIL() << "registering the same name twice must throw";
  } catch (const miso::Error& err) {
    EXPECT_NE(std::string(err.what()).find("already registered"), std::string::npos) << err.what();
  }
}

TEST_F(Unicycle, SamplerIsReproducibleAndPutsTheObstacleInTheWay) {
  double x0a[NX], x0b[NX], refa[(H + 1) * NX], refb[(H + 1) * NX];
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    miso::sample_problem("unicycle", seed, x0a, refa);
    miso::sample_problem("unicycle", seed, x0b, refb);
    for (int i = 0; i < NX; ++i) ASSERT_EQ(x0a[i], x0b[i]);
    ASSERT_GT(x0a[3], 1.0);   // between start (x = 0) and goal (x = 4)
    ASSERT_LT(x0a[3], 3.0);
    ASSERT_LT(std::abs(x0a[4] - 0.5 * refa[1]), 0.31);  // near the straight line to the goal
  }
  miso::sample_problem("unicycle", 1, x0b, refb);
  miso::sample_problem("unicycle", 2, x0a, refa);
  EXPECT_NE(x0a[4], x0b[4]);
}

// Λ = argmin J + beta * violation, with the violation recomputed here from the returned states.
TEST_F(Unicycle, ViolationSelectionPicksTheLowestPenalizedScore) {
  constexpr int B = 64, K = 6;
  const auto pb = miso::sample_problems<double>("unicycle", B, 500);
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> V(0.2, 1.4), W(-1.2, 1.2);
  std::vector<double> cands(static_cast<size_t>(B) * K * H * NU);
  for (size_t i = 0; i < cands.size(); i += NU) { cands[i] = V(g); cands[i + 1] = 0.3 * W(g); }
  miso::SolverOptions o = miso::online_preset("unicycle", miso::Optimizer::BoxDdp);
  miso::Selection<double> sel;
  sel.kind = miso::Selection<double>::Kind::CostPlusViolation;
  sel.beta = 100;
  const auto r = miso::solve<double>(pb, cands.data(), K, o, miso::Mode::Multiple, sel);
  const UnicycleTask::Params p{};
  int with_violation = 0;
  for (int b = 0; b < B; ++b) {
    int best = -1;
    double best_score = INFINITY;
    for (int k = 0; k < K; ++k) {
      const size_t i = static_cast<size_t>(b) * K + k;
      ASSERT_TRUE(std::isfinite(r.cost[i]));
      const double viol = miso::selection_violation<UnicycleTask, double>(
          p, r.controls.data() + i * H * NU, r.states.data() + i * (H + 1) * NX, pb.reference.data() + b * (H + 1) * NX);
      with_violation += viol > 0;
      const double s = r.cost[i] + sel.beta * viol;
      if (s < best_score) { best = k; best_score = s; }
    }
    EXPECT_EQ(r.selected[b], best) << "problem " << b;
  }
  EXPECT_GT(with_violation, 0) << "no candidate touched an obstacle: the test would not see the violation term";
}

TEST_F(Unicycle, OracleSolveImprovesOnTheInitialGuessAndStaysFinite) {
  constexpr int B = 32;
  const auto pb = miso::sample_problems<float>("unicycle", B, 0);
  std::vector<float> zero(static_cast<size_t>(B) * H * NU, 0.f);
  const auto r = miso::solve<float>(pb, zero.data(), 1, miso::oracle_preset("unicycle", miso::Optimizer::BoxDdp),
                                    miso::Mode::Multiple);
  for (int b = 0; b < B; ++b) {
    ASSERT_TRUE(std::isfinite(r.cost[b]));
    EXPECT_LT(r.cost[b], 0.5f * r.initial_cost[b]) << "problem " << b;
  }
}

// The task's GPU kernels (unicycle_cuda.cu) against the CPU solver, float, multiple mode with the
// violation selection. MPPI and iLQR: every candidate's cost within 1e-3 relative of the CPU's (the
// GPU runs the same float operations, -fmad=false; CUDA's and libm's sin/cos differ by an ulp).
// Box-DDP's result is discontinuous in rounding (free-set tests, clamps, accept/reject; cuda/README.md
// "Float parity of box-DDP"): a candidate passes if it matches the CPU in float or in double; at most
// 4 % may match neither, each within 5 % of one of them.
TEST_F(Unicycle, GpuSolveMatchesCpu) {
#if !defined(UNICYCLE_HAS_CUDA)
  GTEST_SKIP() << "miso was built without CUDA";
#else
  if (miso::cuda::visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  constexpr int B = 256, K = 8;
  const auto pb = miso::sample_problems<float>("unicycle", B, 900);
  const auto pbd = miso::sample_problems<double>("unicycle", B, 900);
  std::mt19937_64 g(std::random_device{}());
  std::uniform_real_distribution<float> V(0.2f, 1.4f), W(-0.4f, 0.4f);
  std::vector<float> cands(static_cast<size_t>(B) * K * H * NU);
  for (size_t i = 0; i < cands.size(); i += NU) { cands[i] = V(g); cands[i + 1] = W(g); }
  const std::vector<double> cands_d(cands.begin(), cands.end());
  for (auto opt : {miso::Optimizer::BoxDdp, miso::Optimizer::Ilqr, miso::Optimizer::Mppi}) {
    const auto o = miso::online_preset("unicycle", opt);
    const auto sel = miso::violation_selection<float>(100);
    const auto cpu = miso::solve<float>(pb, cands.data(), K, o, miso::Mode::Multiple, sel, miso::Backend::Cpu);
    const auto gpu = miso::solve<float>(pb, cands.data(), K, o, miso::Mode::Multiple, sel, miso::Backend::Cuda);
    const auto cpud = miso::solve<double>(pbd, cands_d.data(), K, o, miso::Mode::Multiple, miso::violation_selection<double>(100));
    int float_mismatch = 0, no_match = 0, same_selection = 0;
    for (size_t i = 0; i < cpu.cost.size(); ++i) {
      ASSERT_TRUE(std::isfinite(gpu.cost[i])) << "candidate " << i;
      auto close = [&](double ref) { return std::abs(gpu.cost[i] - ref) <= 1e-3 * (1 + std::abs(ref)); };
      if (close(cpu.cost[i])) continue;
      ++float_mismatch;
      ASSERT_EQ(opt, miso::Optimizer::BoxDdp) << miso::optimizer_name(opt) << " candidate " << i << ": GPU " << gpu.cost[i]
                                              << ", CPU float " << cpu.cost[i];
      if (close(cpud.cost[i])) continue;
      ++no_match;
      const double nearer = std::min<double>(std::abs(gpu.cost[i] - cpu.cost[i]) / std::abs(cpu.cost[i]),
                                     std::abs(gpu.cost[i] - cpud.cost[i]) / std::abs(cpud.cost[i]));
      EXPECT_LE(nearer, 0.05) << "box-ddp candidate " << i << ": GPU " << gpu.cost[i] << ", CPU float " << cpu.cost[i]
                              << ", CPU double " << cpud.cost[i];
    }
    // A box-DDP candidate whose float run is ill-conditioned may match neither: the unicycle's
    // sin/cos differ by an ulp between CUDA and glibc, a free-set test or an accept/reject flips, and
    // the iterates part to a nearby solution (H100, 2026-12-14: 28 of 2048 candidates; the 14 printed
    // were within 0.5 % of one of the two CPU costs). More than 4 %, or one more than 5 % away from
    // both, is a real disagreement.
    EXPECT_LE(no_match, static_cast<int>(cpu.cost.size() * 4 / 100)) << "box-ddp candidates matching the CPU in neither float nor double";
    for (int b = 0; b < B; ++b) same_selection += gpu.selected[b] == cpu.selected[b];
    std::printf("unicycle %s: %d of %zu candidates differ from the CPU in float, %d of them from the CPU in double too; %d of %d "
                "selections equal\n", miso::optimizer_name(opt).c_str(), float_mismatch, cpu.cost.size(), no_match, same_selection, B);
  }
#endif
}

}  // namespace
