// The example task's own tests: the spec's numbers (../shared/spec/mppi_generic_cartpole.md), known
// steps computed by hand from its formulas, the control clamp, its Jacobians and cost derivatives
// against central differences (double), its sampler and registration, one MPPI update with the
// spec's settings through the public API, and (built with CUDA, a GPU visible) the GPU against the CPU.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "kernels/common/math.hpp"
#include "miso/error.hpp"
#include "miso/options.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/task_registry.hpp"
#include "mppi_generic_cartpole_task.hpp"
#include "register_mppi_generic_cartpole.hpp"

#if defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
#include "cuda/device_info.h"
#endif

namespace {

using mppi_generic::CartpoleTask;
constexpr int NX = CartpoleTask::NX, NU = CartpoleTask::NU, H = CartpoleTask::H;
constexpr double kPi = miso::km::kPi;

class MppiGenericCartpole : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!miso::has_task(CartpoleTask::kName)) mppi_generic::register_cartpole_task();
  }
};

//! Goal rows (20, 0, pi, 0).
std::vector<double> goal_reference() {
  std::vector<double> ref((H + 1) * NX);
  for (int t = 0; t <= H; ++t) mppi_generic::cartpole_goal(ref.data() + t * NX);
  return ref;
}

// A random state (theta anywhere, so sin and cos take every sign) and an interior control (the
// clamp's kink at +-5 is not differentiable).
void random_point(std::mt19937_64& g, double* x, double* u) {
  std::uniform_real_distribution<double> U(-1, 1);
  x[0] = 5 * U(g); x[1] = 3 * U(g); x[2] = 2 * kPi * U(g); x[3] = 4 * U(g);
  u[0] = 4.5 * U(g);
}

TEST_F(MppiGenericCartpole, ParametersAndSettingsAreTheSpecs) {
  const CartpoleTask::Params p{};
  EXPECT_EQ(H, 100);
  EXPECT_EQ(p.m_cart, 1.0);
  EXPECT_EQ(p.m_pole, 1.0);
  EXPECT_EQ(p.length, 1.0);
  EXPECT_EQ(p.gravity, 9.81);
  EXPECT_EQ(p.dt, 0.02);
  EXPECT_EQ(p.q[0], 50.0); EXPECT_EQ(p.q[1], 10.0); EXPECT_EQ(p.q[2], 200.0); EXPECT_EQ(p.q[3], 1.0);
  EXPECT_EQ(p.r, 0.0);
  EXPECT_EQ(p.terminal_weight, 0.0);
  double lb, ub;
  CartpoleTask::control_bounds<double>(p, &lb, &ub);
  EXPECT_EQ(lb, -5.0);
  EXPECT_EQ(ub, 5.0);
  const miso::SolverOptions o = mppi_generic::spec_mppi_options();
  EXPECT_EQ(o.optimizer, miso::Optimizer::Mppi);
  EXPECT_EQ(o.mppi.samples, 2048);
  EXPECT_EQ(o.mppi.updates, 1);
  ASSERT_EQ(o.mppi.noise_sigma.size(), 1u);
  EXPECT_EQ(o.mppi.noise_sigma[0], 5.0);
  EXPECT_EQ(o.mppi.lambda, 0.25);
  EXPECT_NO_THROW(miso::validate(o, NX, NU, H));
  // Running cost at the zero state toward (20, 0, pi, 0): 50 * 20^2 + 200 * pi^2; no terminal cost.
  const std::vector<double> ref = goal_reference();
  const double x0[NX] = {0, 0, 0, 0}, u0[NU] = {3.0};
  EXPECT_NEAR(CartpoleTask::stage_cost<double>(p, 0, x0, u0, ref.data()), 50 * 400 + 200 * kPi * kPi, 1e-9);
  EXPECT_EQ(CartpoleTask::terminal_cost<double>(p, x0, ref.data()), 0.0);
}

// x_{t+1} = x_t + dt f(x_t, F) with the spec's xddot and thetaddot, evaluated by hand.
TEST_F(MppiGenericCartpole, KnownStepsFromTheFormulas) {
  const CartpoleTask::Params p{};
  double xn[NX];
  {  // hanging at rest, F = 1: s = 0, c = 1 -> xddot = F / m_c = 1, thetaddot = -F / l = -1
    const double x[NX] = {0, 0, 0, 0}, u[NU] = {1};
    CartpoleTask::step<double>(p, x, u, xn, nullptr);
    EXPECT_EQ(xn[0], 0.0);
    EXPECT_EQ(xn[1], 0.02);
    EXPECT_EQ(xn[2], 0.0);
    EXPECT_EQ(xn[3], -0.02);
  }
  {  // theta = pi/2, thetadot = 1, F = 2: s = 1, c = 0 -> den = 2, xddot = (2 + 1) / 2, thetaddot = -2 g / 2
    const double x[NX] = {0.5, -1, kPi / 2, 1}, u[NU] = {2};
    CartpoleTask::step<double>(p, x, u, xn, nullptr);
    EXPECT_NEAR(xn[0], 0.48, 1e-12);
    EXPECT_NEAR(xn[1], -1 + 0.02 * 1.5, 1e-12);
    EXPECT_NEAR(xn[2], kPi / 2 + 0.02, 1e-12);
    EXPECT_NEAR(xn[3], 1 - 0.02 * 9.81, 1e-12);
  }
  {  // upright at rest, F = 9 clamped to 5: s = 0, c = -1 -> xddot = 5, thetaddot = 5
    const double x[NX] = {0, 0, kPi, 0}, u[NU] = {9};
    CartpoleTask::step<double>(p, x, u, xn, nullptr);
    EXPECT_NEAR(xn[1], 0.1, 1e-12);
    EXPECT_NEAR(xn[2], kPi, 1e-15);
    EXPECT_NEAR(xn[3], 0.1, 1e-12);
  }
}

TEST_F(MppiGenericCartpole, ForceIsClampedToTheBoxInsideTheDynamics) {
  const CartpoleTask::Params p{};
  std::mt19937_64 g(std::random_device{}());
  for (int trial = 0; trial < 100; ++trial) {
    double x[NX], u[NU], a[NX], b[NX], ua[NU];
    random_point(g, x, u);
    for (double f : {5.0, -5.0}) {
      const double over[NU] = {f * (1.01 + trial)}, at[NU] = {f};
      CartpoleTask::step<double>(p, x, over, a, ua);
      CartpoleTask::step<double>(p, x, at, b, nullptr);
      for (int i = 0; i < NX; ++i) ASSERT_EQ(a[i], b[i]) << "force " << over[0] << " acts beyond the box";
      EXPECT_EQ(ua[0], over[0]) << "u_applied is the input (the clamp acts inside the physics)";
      double A[NX * NX], B[NX * NU];
      CartpoleTask::step_jacobians<double>(p, x, over, A, B);
      for (int i = 0; i < NX; ++i) ASSERT_EQ(B[i], 0.0) << "outside the box the force has no effect";
    }
  }
}

TEST_F(MppiGenericCartpole, StepJacobiansMatchCentralDifferences) {
  const CartpoleTask::Params p{};
  std::mt19937_64 g(std::random_device{}());
  for (int trial = 0; trial < 300; ++trial) {
    double x[NX], u[NU], A[NX * NX], B[NX * NU], A2[NX * NX], B2[NX * NU];
    random_point(g, x, u);
    CartpoleTask::step_jacobians<double>(p, x, u, A, B);
    CartpoleTask::linearize<double>(p, x, u, A2, B2);
    for (int i = 0; i < NX * NX; ++i) ASSERT_EQ(A[i], A2[i]);
    for (int i = 0; i < NX * NU; ++i) ASSERT_EQ(B[i], B2[i]);
    const double h = 1e-6;
    for (int j = 0; j < NX + NU; ++j) {
      double xp[NX], xm[NX], up[NU], um[NU], fp[NX], fm[NX];
      std::copy(x, x + NX, xp); std::copy(x, x + NX, xm); std::copy(u, u + NU, up); std::copy(u, u + NU, um);
      if (j < NX) { xp[j] += h; xm[j] -= h; } else { up[j - NX] += h; um[j - NX] -= h; }
      CartpoleTask::step<double>(p, xp, up, fp, nullptr);
      CartpoleTask::step<double>(p, xm, um, fm, nullptr);
      for (int i = 0; i < NX; ++i) {
        const double fd = (fp[i] - fm[i]) / (2 * h), an = j < NX ? A[i * NX + j] : B[i * NU + j - NX];
        ASSERT_NEAR(an, fd, 1e-7 * (1 + std::abs(fd))) << "d x'[" << i << "] / d " << (j < NX ? "x" : "u") << "[" << j % NX << "]";
      }
    }
  }
}

// The default costs (r = 0, no terminal cost) and one with every term on, so that lu, luu and the
// terminal derivatives are checked against something that is not zero.
TEST_F(MppiGenericCartpole, CostDerivativesMatchCentralDifferences) {
  CartpoleTask::Params on{};
  on.r = 0.3;
  on.terminal_weight = 0.5;
  std::mt19937_64 g(std::random_device{}());
  const std::vector<double> refv = goal_reference();
  const double* ref = refv.data();
  for (const CartpoleTask::Params& p : {CartpoleTask::Params{}, on}) {
    for (int trial = 0; trial < 200; ++trial) {
      double x[NX], u[NU], lx[NX], lu[NU], lxx[NX * NX], luu[NU * NU], lux[NU * NX], tx[NX], txx[NX * NX];
      random_point(g, x, u);
      CartpoleTask::stage_cost_derivatives<double>(p, 0, x, u, ref, lx, lu, lxx, luu, lux);
      CartpoleTask::terminal_cost_derivatives<double>(p, x, ref, tx, txx);
      const double h = 1e-5;
      for (int j = 0; j < NX + NU; ++j) {
        double xp[NX], xm[NX], up[NU], um[NU];
        std::copy(x, x + NX, xp); std::copy(x, x + NX, xm); std::copy(u, u + NU, up); std::copy(u, u + NU, um);
        if (j < NX) { xp[j] += h; xm[j] -= h; } else { up[j - NX] += h; um[j - NX] -= h; }
        const double fd = (CartpoleTask::stage_cost<double>(p, 0, xp, up, ref) - CartpoleTask::stage_cost<double>(p, 0, xm, um, ref)) / (2 * h);
        ASSERT_NEAR(j < NX ? lx[j] : lu[j - NX], fd, 1e-6 * (1 + std::abs(fd))) << "stage gradient " << j;
        // Hessian rows: central differences of the analytic gradient (exact for this quadratic cost).
        double gp[NX], gm[NX], gup[NU], gum[NU], hxx[NX * NX], huu[NU * NU], hux[NU * NX];
        CartpoleTask::stage_cost_derivatives<double>(p, 0, xp, up, ref, gp, gup, hxx, huu, hux);
        CartpoleTask::stage_cost_derivatives<double>(p, 0, xm, um, ref, gm, gum, hxx, huu, hux);
        for (int i = 0; i < NX; ++i) {
          const double fdh = (gp[i] - gm[i]) / (2 * h);
          ASSERT_NEAR(j < NX ? lxx[i * NX + j] : lux[(j - NX) * NX + i], fdh, 1e-6 * (1 + std::abs(fdh))) << "lxx/lux " << i << "," << j;
        }
        if (j >= NX) {
          ASSERT_NEAR(luu[0], (gup[0] - gum[0]) / (2 * h), 1e-6 * (1 + luu[0])) << "luu";
        }
        if (j < NX) {
          const double fdt = (CartpoleTask::terminal_cost<double>(p, xp, ref) - CartpoleTask::terminal_cost<double>(p, xm, ref)) / (2 * h);
          ASSERT_NEAR(tx[j], fdt, 1e-6 * (1 + std::abs(fdt))) << "terminal gradient " << j;
          double tp[NX], tm[NX], th[NX * NX];
          CartpoleTask::terminal_cost_derivatives<double>(p, xp, ref, tp, th);
          CartpoleTask::terminal_cost_derivatives<double>(p, xm, ref, tm, th);
          for (int i = 0; i < NX; ++i)
            ASSERT_NEAR(txx[i * NX + j], (tp[i] - tm[i]) / (2 * h), 1e-6 * (1 + std::abs(txx[i * NX + j]))) << "terminal Hessian";
        }
      }
    }
  }
}

TEST_F(MppiGenericCartpole, RegistryServesTheTask) {
  const miso::TaskEntry& e = miso::find_task(CartpoleTask::kName);
  EXPECT_EQ(e.shape.nx, NX);
  EXPECT_EQ(e.shape.nu, NU);
  EXPECT_EQ(e.shape.horizon, H);
  EXPECT_TRUE(e.is_angle[2]);
  EXPECT_FALSE(e.is_angle[0]);
  EXPECT_EQ(miso::default_optimizer(CartpoleTask::kName), miso::Optimizer::Mppi);
  try {
    mppi_generic::register_cartpole_task();
    FAIL() << "registering the same name twice must throw";
  } catch (const miso::Error& err) {
    EXPECT_NE(std::string(err.what()).find("already registered"), std::string::npos) << err.what();
  }
}

TEST_F(MppiGenericCartpole, SamplerIsReproducibleAndAimsAtTheGoal) {
  double x0a[NX], x0b[NX], refa[(H + 1) * NX], refb[(H + 1) * NX];
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    miso::sample_problem(CartpoleTask::kName, seed, x0a, refa);
    miso::sample_problem(CartpoleTask::kName, seed, x0b, refb);
    for (int i = 0; i < NX; ++i) ASSERT_EQ(x0a[i], x0b[i]);
    ASSERT_LE(std::abs(x0a[0]), 1.0);
    ASSERT_LE(std::abs(x0a[2]), 0.3);
    for (int t = 0; t <= H; ++t) {
      ASSERT_EQ(refa[t * NX + 0], 20.0);
      ASSERT_EQ(refa[t * NX + 2], kPi);
    }
  }
  miso::sample_problem(CartpoleTask::kName, 1, x0a, refa);
  miso::sample_problem(CartpoleTask::kName, 2, x0b, refb);
  EXPECT_NE(x0a[0], x0b[0]);
}

// One spec update (2 048 samples, sigma 5, lambda 0.25) from zero force at the zero state: the new
// sequence stays in the box, and its cost is below the zero sequence's (pushing the cart toward
// x = 20 lowers the dominant 50 (x - 20)^2 term; the weights concentrate on such samples).
TEST_F(MppiGenericCartpole, OneSpecUpdateImprovesOnZeroForce) {
  miso::ProblemBatch<float> pb;
  pb.task = CartpoleTask::kName;
  pb.B = 1;
  pb.x0.assign(NX, 0.f);
  const std::vector<double> ref = goal_reference();
  pb.reference.assign(ref.begin(), ref.end());
  std::vector<float> zero(H * NU, 0.f);
  const auto r = miso::solve<float>(pb, zero.data(), 1, mppi_generic::spec_mppi_options(), miso::Mode::Multiple);
  ASSERT_TRUE(std::isfinite(r.cost[0]));
  EXPECT_FALSE(r.diverged[0]);
  EXPECT_LT(r.cost[0], r.initial_cost[0]);
  for (float f : r.controls) {
    ASSERT_GE(f, -5.f);
    ASSERT_LE(f, 5.f);
  }
}

// The task's GPU kernels (mppi_generic_cartpole_cuda.cu; at 2 048 samples and B x K = 4 the
// block-per-candidate MPPI, cuda/solvers/mppi_block.cuh) against the CPU, in double. The MPPI GPU
// parity bound (tests/cuda/solvers_test.cpp: abs 1e-9, rel 1e-8) assumes costs of order 1; here J
// is ~1e6 and λ = 0.25, so a last-bit difference of the device's sin/cos moves S_k by ~1e-10 and a
// weight by ~1e-9 relative: to the bound is added 10x how far the CPU itself moves when x0 and the
// candidates move by one ulp (the same kind of perturbation), measured live per element.
TEST_F(MppiGenericCartpole, GpuSolveMatchesCpu) {
#if !defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
  GTEST_SKIP() << "miso was built without CUDA";
#else
  if (miso::cuda::visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  constexpr int B = 2, K = 2;
  const std::uint64_t seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  auto pb = miso::sample_problems<double>(CartpoleTask::kName, B, seed % 100000);
  std::fill(pb.x0.begin(), pb.x0.begin() + NX, 0.0);  // problem 0: the spec's zero state
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> F(-5, 5);
  std::vector<double> cands(static_cast<size_t>(B) * K * H * NU);
  for (size_t i = 0; i < cands.size(); ++i) cands[i] = i < static_cast<size_t>(H) ? 0.0 : F(g);
  const auto o = mppi_generic::spec_mppi_options(2048, seed);
  const auto cpu = miso::solve<double>(pb, cands.data(), K, o, miso::Mode::Multiple);
  auto nudged_pb = pb;
  for (double& v : nudged_pb.x0) v = std::nextafter(v, 1e300);
  auto nudged = cands;
  for (double& v : nudged) v = std::nextafter(v, 1e300);
  const auto cpu_n = miso::solve<double>(nudged_pb, nudged.data(), K, o, miso::Mode::Multiple);
  const auto gpu = miso::solve<double>(pb, cands.data(), K, o, miso::Mode::Multiple, {}, miso::Backend::Cuda);
  EXPECT_EQ(gpu.diverged, cpu.diverged);
  EXPECT_EQ(gpu.selected, cpu.selected);
  double worst = 0;
  auto check = [&](const std::vector<double>& a, const std::vector<double>& e, const std::vector<double>& en, const char* what) {
    ASSERT_EQ(a.size(), e.size());
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_TRUE(std::isfinite(a[i]) && std::isfinite(e[i])) << what << " " << i;  // NaN never passes
      const double bound = 1e-9 + 1e-8 * std::abs(e[i]) + 10 * std::abs(e[i] - en[i]);
      worst = std::max(worst, std::abs(a[i] - e[i]) / bound);
      ASSERT_LE(std::abs(a[i] - e[i]), bound) << what << " " << i << ": GPU " << a[i] << ", CPU " << e[i] << ", nudged CPU " << en[i];
    }
  };
  check(gpu.cost, cpu.cost, cpu_n.cost, "cost");
  check(gpu.controls, cpu.controls, cpu_n.controls, "controls");
  check(gpu.states, cpu.states, cpu_n.states, "states");
  std::printf("mppi_generic_cartpole GPU vs CPU (double, 2048 samples): worst |diff| / bound %.3g\n", worst);
  // Float (the closed loop's precision): finite, in the box.
  const auto pbf = miso::sample_problems<float>(CartpoleTask::kName, B, seed % 100000);
  const std::vector<float> cf(cands.begin(), cands.end());
  const auto gf = miso::solve<float>(pbf, cf.data(), K, o, miso::Mode::Multiple, {}, miso::Backend::Cuda);
  for (float c : gf.cost) ASSERT_TRUE(std::isfinite(c));
  for (float f : gf.controls) ASSERT_TRUE(f >= -5.f && f <= 5.f);
#endif
}

}  // namespace
