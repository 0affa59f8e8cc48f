// Task math in kernels/tasks: every Jacobian and cost derivative against central differences in
// double, the dynamics against the reference fixtures' own trajectories, and the problem samplers
// against NumPy's stream.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "common/allclose.hpp"
#include "common/fixtures.hpp"
#include "miso/sampling.hpp"
#include "miso/tasks.hpp"

namespace miso {
namespace {

using test::Tol;

// Central-difference Jacobians of Task::step at (x, u).
template <class Task>
void fd_jacobians(const typename Task::Params& p, const double* x, const double* u, double* A, double* B, double h) {
  constexpr int NX = Task::NX, NU = Task::NU;
  double xp[NX], xm[NX], up[NU], um[NU], fp[NX], fm[NX];
  for (int j = 0; j < NX + NU; ++j) {
    for (int i = 0; i < NX; ++i) xp[i] = xm[i] = x[i];
    for (int i = 0; i < NU; ++i) up[i] = um[i] = u[i];
    if (j < NX) { xp[j] += h; xm[j] -= h; } else { up[j - NX] += h; um[j - NX] -= h; }
    Task::template step<double>(p, xp, up, fp, nullptr);
    Task::template step<double>(p, xm, um, fm, nullptr);
    for (int i = 0; i < NX; ++i) {
      const double d = (fp[i] - fm[i]) / (2 * h);
      if (j < NX) A[i * NX + j] = d; else B[i * NU + (j - NX)] = d;
    }
  }
}

// Random interior points (no clamp, wrap or joint limit within h of the point).
template <class Task>
void random_point(std::mt19937_64& g, double* x, double* u);

template <> void random_point<CartpoleTask>(std::mt19937_64& g, double* x, double* u) {
  std::uniform_real_distribution<double> d(-1, 1);
  x[0] = 2 * d(g); x[1] = d(g); x[2] = 1.2 * d(g); x[3] = 0.7 * d(g); u[0] = 5 * d(g);
}
template <> void random_point<DrivingTask>(std::mt19937_64& g, double* x, double* u) {
  std::uniform_real_distribution<double> d(-1, 1);
  x[0] = 10 * d(g); x[1] = 10 * d(g); x[2] = 2.5 * d(g); x[3] = 8 + 6 * d(g); x[4] = 0.3 * d(g);
  u[0] = 2.5 * d(g); u[1] = 0.4 * d(g);
}
template <> void random_point<ReacherTask>(std::mt19937_64& g, double* x, double* u) {
  std::uniform_real_distribution<double> d(-1, 1);
  x[0] = 3 * d(g); x[1] = 2 * d(g); x[2] = 0.1 * d(g); x[3] = 0.1 * d(g); x[4] = 3 * d(g); x[5] = 3 * d(g);
  u[0] = 0.9 * d(g); u[1] = 0.9 * d(g);
}
template <> void random_point<ToyTask>(std::mt19937_64& g, double* x, double* u) {
  std::uniform_real_distribution<double> d(-1, 1);
  x[0] = 2 * d(g); u[0] = 0.9 * d(g);
}

template <class Task>
class TaskDerivatives : public ::testing::Test {};
using AllTasks = ::testing::Types<CartpoleTask, DrivingTask, ReacherTask, ToyTask>;
TYPED_TEST_SUITE(TaskDerivatives, AllTasks);

TYPED_TEST(TaskDerivatives, StepJacobiansMatchCentralDifferences) {
  using T = TypeParam;
  constexpr int NX = T::NX, NU = T::NU;
  const typename T::Params p{};
  std::mt19937_64 g(7);
  for (int trial = 0; trial < 200; ++trial) {
    double x[NX], u[NU], A[NX * NX], B[NX * NU], Af[NX * NX], Bf[NX * NU];
    random_point<T>(g, x, u);
    T::template step_jacobians<double>(p, x, u, A, B);
    fd_jacobians<T>(p, x, u, Af, Bf, 1e-6);
    ASSERT_TRUE(test::allclose(A, Af, NX * NX, Tol{1e-7, 1e-6})) << T::kName << " trial " << trial;
    ASSERT_TRUE(test::allclose(B, Bf, NX * NU, Tol{1e-7, 1e-6})) << T::kName << " trial " << trial;
  }
}

TYPED_TEST(TaskDerivatives, CostGradientsMatchCentralDifferences) {
  using T = TypeParam;
  constexpr int NX = T::NX, NU = T::NU;
  const typename T::Params p{};
  std::mt19937_64 g(11);
  std::normal_distribution<double> n(0, 0.3);
  const double h = 1e-6;
  for (int trial = 0; trial < 200; ++trial) {
    double x[NX], u[NU], ref[NX];
    random_point<T>(g, x, u);
    for (int i = 0; i < NX; ++i) ref[i] = x[i] + n(g);
    double lx[NX], lu[NU], lxx[NX * NX], luu[NU * NU], lux[NU * NX];
    T::template stage_cost_derivatives<double>(p, 0, x, u, ref, lx, lu, lxx, luu, lux);
    double fx[NX], fu[NU];
    for (int i = 0; i < NX + NU; ++i) {
      double xp[NX], xm[NX], up[NU], um[NU];
      for (int k = 0; k < NX; ++k) xp[k] = xm[k] = x[k];
      for (int k = 0; k < NU; ++k) up[k] = um[k] = u[k];
      if (i < NX) { xp[i] += h; xm[i] -= h; } else { up[i - NX] += h; um[i - NX] -= h; }
      const double d = (T::template stage_cost<double>(p, 0, xp, up, ref) - T::template stage_cost<double>(p, 0, xm, um, ref)) / (2 * h);
      if (i < NX) fx[i] = d; else fu[i - NX] = d;
    }
    ASSERT_TRUE(test::allclose(lx, fx, NX, Tol{1e-6, 1e-6})) << T::kName << " trial " << trial;
    ASSERT_TRUE(test::allclose(lu, fu, NU, Tol{1e-6, 1e-6})) << T::kName << " trial " << trial;
    double tx[NX], txx[NX * NX];
    T::template terminal_cost_derivatives<double>(p, x, ref, tx, txx);
    for (int i = 0; i < NX; ++i) {
      double xp[NX], xm[NX];
      for (int k = 0; k < NX; ++k) xp[k] = xm[k] = x[k];
      xp[i] += h; xm[i] -= h;
      fx[i] = (T::template terminal_cost<double>(p, xp, ref) - T::template terminal_cost<double>(p, xm, ref)) / (2 * h);
    }
    ASSERT_TRUE(test::allclose(tx, fx, NX, Tol{1e-6, 1e-6})) << T::kName << " trial " << trial;
    // The Hessian model must be symmetric positive semi-definite (diagonal dominance is not
    // assumed: check v^T H v >= 0 on random directions).
    for (int rep = 0; rep < 10; ++rep) {
      double v[NX], q = 0;
      for (int i = 0; i < NX; ++i) v[i] = n(g);
      for (int i = 0; i < NX; ++i)
        for (int j = 0; j < NX; ++j) { q += v[i] * lxx[i * NX + j] * v[j]; ASSERT_DOUBLE_EQ(lxx[i * NX + j], lxx[j * NX + i]); }
      ASSERT_GE(q, -1e-12) << T::kName;
    }
  }
}

// Exact Hessians where the cost is quadratic: compare with differences of the gradient.
TEST(TaskDerivatives, QuadraticCostHessiansAreExact) {
  const CartpoleTask::Params pc{};
  const double x[4] = {0.3, -0.2, 0.5, 0.1}, ref[4] = {1, 0, 0, 0}, u[1] = {2};
  double lx[4], lu[1], lxx[16], luu[1], lux[4];
  CartpoleTask::stage_cost_derivatives<double>(pc, 0, x, u, ref, lx, lu, lxx, luu, lux);
  EXPECT_DOUBLE_EQ(lxx[0], 0.1);
  EXPECT_DOUBLE_EQ(lxx[2 * 4 + 2], 1.0);
  EXPECT_DOUBLE_EQ(luu[0], 1e-4);
  const DrivingTask::Params pd{};
  const double z[5] = {1, 2, 3.1, 5, 0.1}, zr[5] = {0, 0, -3.1, 4, 0}, a[2] = {1, -0.2};
  double dx[5], du[2], dxx[25], duu[4], dux[10];
  DrivingTask::stage_cost_derivatives<double>(pd, 0, z, a, zr, dx, du, dxx, duu, dux);
  // Heading error 3.1 - (-3.1) = 6.2 wraps to 6.2 - 2 pi: the gradient uses the wrapped error.
  EXPECT_NEAR(dx[2], 2 * 10.0 * (6.2 - 2 * km::kPi), 1e-12);
  EXPECT_DOUBLE_EQ(dxx[2 * 5 + 2], 20.0);
  EXPECT_DOUBLE_EQ(duu[3], 20.0);
}

TEST(DrivingTask, LinearizationIsTheExactJacobianAwayFromClipping) {
  const DrivingTask::Params p{};
  std::mt19937_64 g(3);
  for (int trial = 0; trial < 100; ++trial) {
    double x[5], u[2], A[25], B[10], Al[25], Bl[10];
    random_point<DrivingTask>(g, x, u);
    DrivingTask::step_jacobians<double>(p, x, u, A, B);
    DrivingTask::linearize<double>(p, x, u, Al, Bl);
    ASSERT_TRUE(test::allclose(Al, A, 25, Tol{1e-12, 1e-12}));
    ASSERT_TRUE(test::allclose(Bl, B, 10, Tol{1e-12, 1e-12}));
  }
  // Near standstill the linearization keeps steering controllable (nuPlan's min velocity).
  const double x[5] = {0, 0, 0.2, 0.0, 0.1}, u[2] = {0, 0};
  double Al[25], Bl[10];
  DrivingTask::linearize<double>(p, x, u, Al, Bl);
  EXPECT_NEAR(Al[2 * 5 + 4], 0.01 * 0.2 / (3.089 * std::cos(0.1) * std::cos(0.1)), 1e-15);
}

TEST(DrivingTask, StepClipsInputsAndReportsTheAppliedSteeringRate) {
  const DrivingTask::Params p{};
  const double z[5] = {0, 0, 0, 10, 1.0}, u[2] = {5, 0.5};
  double zn[5], ua[2];
  DrivingTask::step<double>(p, z, u, zn, ua);
  EXPECT_DOUBLE_EQ(ua[0], 3.0);                    // accel clipped
  EXPECT_DOUBLE_EQ(zn[4], 1.047197);               // steering clipped at 60 deg
  EXPECT_NEAR(ua[1], (1.047197 - 1.0) / 0.2, 1e-12);  // the rate that was actually applied
  EXPECT_DOUBLE_EQ(zn[3], 10.6);
}

TEST(Math, WrapAngleIsFlooredModulo) {
  EXPECT_DOUBLE_EQ(km::wrap_angle(km::kPi), -km::kPi);  // [-pi, pi)
  EXPECT_DOUBLE_EQ(km::wrap_angle(-km::kPi), -km::kPi);
  EXPECT_NEAR(km::wrap_angle(3 * km::kPi / 2), -km::kPi / 2, 1e-15);
  EXPECT_NEAR(km::wrap_angle(-7.0), -7.0 + 2 * km::kPi, 1e-15);
  for (double a = -20; a < 20; a += 0.37) {
    const double w = km::wrap_angle(a);
    EXPECT_GE(w, -km::kPi);
    EXPECT_LT(w, km::kPi);
    EXPECT_NEAR(std::remainder(w - a, 2 * km::kPi), 0.0, 1e-12);
  }
}

// The fixtures' states are the reference implementation's own rollouts of its controls.
TEST(CartpoleTask, ReproducesTheReferenceRollouts) {
  const auto fx = test::load_fixture_json("cartpole_boxddp.json");
  const CartpoleTask::Params p{};
  double worst = 0;
  for (const auto& prob : fx["problems"]) {
    for (const char* which : {"online", "oracle"}) {
      const auto& s = prob[which];
      float x[4], u[1], xn[4];
      for (int i = 0; i < 4; ++i) x[i] = prob["state"][i].get<float>();
      for (int t = 0; t < 9; ++t) {
        u[0] = s["controls"][t][0].get<float>();
        CartpoleTask::step<float>(p, x, u, xn, nullptr);
        for (int i = 0; i < 4; ++i) {
          const double e = s["states"][t + 1][i].get<double>();
          worst = std::max(worst, std::fabs(xn[i] - e) / (1e-3 + std::fabs(e)));
          x[i] = xn[i];
        }
      }
    }
  }
  EXPECT_LT(worst, 1e-4);
}

TEST(DrivingTask, ReproducesTheReferenceRollouts) {
  const auto fx = test::load_fixture_json("driving_ilqr.json");
  const DrivingTask::Params p{};
  double worst = 0;
  for (const auto& prob : fx["problems"]) {
    for (const auto& it : prob["after"].items()) {
      const auto& s = it.value();
      double z[5], zn[5], u[2], ua[2];
      for (int i = 0; i < 5; ++i) z[i] = prob["state"][i].get<double>();
      for (int t = 0; t < 40; ++t) {
        u[0] = s["controls"][t][0].get<double>();
        u[1] = s["controls"][t][1].get<double>();
        DrivingTask::step<double>(p, z, u, zn, ua);
        for (int i = 0; i < 5; ++i) {
          const double e = s["states"][t + 1][i].get<double>();
          worst = std::max(worst, std::fabs(zn[i] - e) / (1e-6 + std::fabs(e)));
          z[i] = zn[i];
        }
      }
    }
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(ReacherTask, RestsWithoutTorqueAndAcceleratesWithIt) {
  const ReacherTask::Params p{};
  const double s[6] = {0.3, 0.5, 0.05, -0.02, 0, 0}, zero[2] = {0, 0}, push[2] = {1, 0};
  double sn[6];
  ReacherTask::step<double>(p, s, zero, sn, nullptr);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(sn[i], s[i]);
  ReacherTask::step<double>(p, s, push, sn, nullptr);
  EXPECT_GT(sn[4], 0);  // shoulder torque accelerates the shoulder forward
  EXPECT_LT(sn[5], 0);  // and the wrist backwards (inertial coupling)
  // to_target moves opposite to the finger: target fixed in the world.
  double f0[2], f1[2];
  ReacherTask::finger<double>(p, s[0], s[1], f0);
  ReacherTask::finger<double>(p, sn[0], sn[1], f1);
  EXPECT_NEAR(sn[2] + f1[0], s[2] + f0[0], 1e-15);
  EXPECT_NEAR(sn[3] + f1[1], s[3] + f0[1], 1e-15);
}

// The wrist limit is MuJoCo's soft constraint (kernels/tasks/reacher.hpp; against MuJoCo itself in
// reacher_mujoco_test.cpp): it acts only from a step that starts past 160 deg, so a fast wrist
// passes 160 deg, and it pushes back (and damps) once past.
TEST(ReacherTask, WristLimitIsSoftAndActsFromTheStartOfAStep) {
  const ReacherTask::Params p{};
  double s[6] = {0, 2.79, 0, 0, 0, 3.0}, sn[6], free_sn[6];
  const double u[2] = {0, 1};
  ReacherTask::step<double>(p, s, u, sn, nullptr);  // starts inside the range: no constraint yet
  EXPECT_GT(sn[1], p.wrist_limit);
  EXPECT_GT(sn[5], 3.0);
  s[1] = p.wrist_limit + 0.05;                      // starts past it: pushed back
  ReacherTask::step<double>(p, s, u, sn, nullptr);
  ReacherTask::Params no_limit = p;
  no_limit.wrist_limit = 10;
  ReacherTask::step<double>(no_limit, s, u, free_sn, nullptr);
  EXPECT_LT(sn[5], free_sn[5] - 1.0);
  // Full torque from rest settles past the limit, where the constraint balances the motor.
  double x[6] = {0, 0, 0, 0, 0, 0};
  for (int t = 0; t < 250; ++t) {
    ReacherTask::step<double>(p, x, u, sn, nullptr);
    for (int i = 0; i < 6; ++i) x[i] = sn[i];
  }
  EXPECT_NEAR(x[1] * 180 / km::kPi, 164.75, 0.01);
  EXPECT_NEAR(x[5], 0.0, 1e-6);
  // Symmetric on the other side, and no force when leaving the limit fast enough.
  s[1] = -(p.wrist_limit + 0.05);
  s[5] = -3;
  const double v[2] = {0, -1};
  ReacherTask::step<double>(p, s, v, sn, nullptr);
  ReacherTask::step<double>(no_limit, s, v, free_sn, nullptr);
  EXPECT_GT(sn[5], free_sn[5] + 1.0);
  s[1] = p.wrist_limit + 0.01;
  s[5] = -5;
  ReacherTask::step<double>(p, s, v, sn, nullptr);
  ReacherTask::step<double>(no_limit, s, v, free_sn, nullptr);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(sn[i], free_sn[i]) << i;
}

// Inside the limit the dynamics are smooth again: the dual-number Jacobians against central
// differences at points past the limit (in the impedance's transition width 0.001 rad and beyond),
// away from the switches (the limit's edge, solimp's width, the force's sign).
TEST(ReacherTask, JacobiansMatchCentralDifferencesPastTheWristLimit) {
  const ReacherTask::Params p{};
  std::mt19937_64 g(13);
  std::uniform_real_distribution<double> d(-1, 1);
  int checked = 0;
  for (int trial = 0; trial < 400 && checked < 150; ++trial) {
    const double side = d(g) < 0 ? -1 : 1;
    const double past = trial % 3 == 0 ? 1e-4 + 8e-4 * (0.5 + 0.5 * d(g)) : 0.002 + 0.2 * (0.5 + 0.5 * d(g));
    double x[6] = {3 * d(g), side * (p.wrist_limit + past), 0.1 * d(g), 0.1 * d(g), 3 * d(g), 3 * d(g)};
    double u[2] = {0.9 * d(g), 0.9 * d(g)};
    // Skip points within the differencing step of a switch: solimp's width, the force turning off.
    const double dist = -past;
    if (std::fabs(std::fabs(dist) - p.solimp_width) < 1e-5 || std::fabs(std::fabs(dist) - 0.5 * p.solimp_width) < 1e-5) continue;
    double sa[6], sb[6];
    ReacherTask::step<double>(p, x, u, sa, nullptr);
    ReacherTask::Params no_limit = p;
    no_limit.wrist_limit = 10;
    ReacherTask::step<double>(no_limit, x, u, sb, nullptr);
    if (std::fabs(sa[5] - sb[5]) < 1e-3) continue;  // force (nearly) off: too close to its switch
    double A[36], B[12], Af[36], Bf[12];
    ReacherTask::step_jacobians<double>(p, x, u, A, B);
    fd_jacobians<ReacherTask>(p, x, u, Af, Bf, 1e-7);
    ASSERT_TRUE(test::allclose(A, Af, 36, Tol{1e-6, 1e-5})) << "trial " << trial << " past " << past;
    ASSERT_TRUE(test::allclose(B, Bf, 12, Tol{1e-6, 1e-5})) << "trial " << trial << " past " << past;
    ++checked;
  }
  EXPECT_GE(checked, 100);
}

// np.random.seed(0); [np.random.uniform(a, b) for the five ranges], rounded to 2 decimals.
TEST(Sampling, CartpoleDrawsNumpysInstances) {
  double x0[4], ref[40];
  sample_problem("cartpole", 0, x0, ref);
  EXPECT_FLOAT_EQ(x0[0], 0.20f);   // -2 + 4 * 0.5488135039273248
  EXPECT_FLOAT_EQ(x0[1], 0.43f);   // -1 + 2 * 0.7151893663724195
  EXPECT_FLOAT_EQ(x0[2], 0.32f);   // -pi/2 + pi * 0.6027633760716439
  EXPECT_FLOAT_EQ(x0[3], 0.07f);   // -pi/4 + pi/2 * 0.5448831829968969
  EXPECT_FLOAT_EQ(ref[0], -0.31f); // -2 + 4 * 0.4236547993389047
  EXPECT_FLOAT_EQ(ref[9 * 4], -0.31f);
  EXPECT_EQ(ref[9 * 4 + 2], 0.0);
}

TEST(Sampling, ReacherTargetsLieInTheirAnnulus) {
  const ReacherTask::Params p{};
  for (int seed = 0; seed < 200; ++seed) {
    double x0[6], ref[66], f[2];
    sample_problem("reacher", seed, x0, ref);
    ReacherTask::finger<double>(p, x0[0], x0[1], f);
    const double tx = x0[2] + f[0], ty = x0[3] + f[1], r = std::hypot(tx, ty);
    EXPECT_NEAR(tx, ref[0], 1e-6);
    EXPECT_NEAR(ty, ref[1], 1e-6);
    EXPECT_GE(r, 0.05 - 1e-6);
    EXPECT_LE(r, 0.20 + 1e-6);
    EXPECT_LE(std::fabs(x0[1]), p.wrist_limit + 1e-6);
  }
}

TEST(Sampling, SameSeedSameProblemAndUnknownTaskIsAnError) {
  const auto a = sample_problems<double>("driving", 3, 42), b = sample_problems<double>("driving", 3, 42);
  EXPECT_EQ(a.x0, b.x0);
  EXPECT_EQ(a.reference, b.reference);
  EXPECT_THROW(sample_problems<double>("quadrotor", 1, 0), Error);
  EXPECT_THROW(sample_problems<double>("cartpole", 0, 0), Error);
}

}  // namespace
}  // namespace miso
