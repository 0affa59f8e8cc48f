// Tests of miso/solvers/ilqr.hpp: nuPlan's own iterates (fixtures/driving_ilqr.json, spec/reference.md
// §7.3), the exact LQR step against a dense KKT solve (with and without a cost cross term), the trust
// region's monotone descent on LQ problems, sampled driving problems, every built-in task, and
// bit-for-bit determinism across call order and threads.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <random>
#include <vector>

#include "common/allclose.hpp"
#include "common/driving_problems.hpp"
#include "common/fixtures.hpp"
#include "common/lq_task.hpp"
#include "miso/solvers/ilqr.hpp"
#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "kernels/tasks/reacher.hpp"
#include "kernels/tasks/toy.hpp"
#include "miso/error.hpp"

namespace miso {
namespace {

using test::DrivingProblem;
using test::sample_driving_problem;
using test::TestRng;
using test::Tol;

//! Largest |a - e| / max(|e|, floor) over n values: the figure the report quotes per iteration count.
double worst_rel(const double* a, const double* e, size_t n, double floor) {
  double w = 0;
  for (size_t i = 0; i < n; ++i) w = std::max(w, std::fabs(a[i] - e[i]) / std::max(std::fabs(e[i]), floor));
  return w;
}

// ---------------------------------------------------------------------------------------------
// 1. nuPlan's ILQRSolver in MISO's run_ilqr loop (fixtures/driving_ilqr.json).

struct DrivingCase {
  std::vector<double> x0, ref, u0;  // (NX), ((H+1),NX), (H,NU)
  double initial_cost = 0;
  struct After { int n; double cost; std::vector<double> u, x; };
  std::vector<After> after;
};

std::vector<double> flatten(const nlohmann::json& rows) {
  std::vector<double> v;
  for (const auto& r : rows) {
    if (r.is_array()) for (const auto& c : r) v.push_back(c.get<double>());
    else v.push_back(r.get<double>());
  }
  return v;
}

const std::vector<DrivingCase>& driving_cases() {
  static const std::vector<DrivingCase> cases = [] {
    const auto j = test::load_fixture_json("driving_ilqr.json");
    std::vector<DrivingCase> out;
    for (const auto& pj : j.at("problems")) {
      DrivingCase c;
      c.x0 = flatten(pj.at("state"));
      c.ref = flatten(pj.at("reference"));
      c.u0 = flatten(pj.at("initial_controls"));
      c.initial_cost = pj.at("initial_cost").get<double>();
      for (int n : {1, 2, 5, 20}) {
        const auto& a = pj.at("after").at(std::to_string(n));
        c.after.push_back({n, a.at("cost").get<double>(), flatten(a.at("controls")), flatten(a.at("states"))});
      }
      out.push_back(std::move(c));
    }
    return out;
  }();
  return cases;
}

constexpr int DNX = DrivingTask::NX, DNU = DrivingTask::NU, DH = DrivingTask::H;

TEST(IlqrDrivingFixture, ShapesAsExpected) {
  const auto& cases = driving_cases();
  ASSERT_EQ(cases.size(), 12u);
  for (const auto& c : cases) {
    ASSERT_EQ(c.x0.size(), size_t(DNX));
    ASSERT_EQ(c.ref.size(), size_t((DH + 1) * DNX));
    ASSERT_EQ(c.u0.size(), size_t(DH * DNU));
    for (const auto& a : c.after) {
      ASSERT_EQ(a.u.size(), size_t(DH * DNU));
      ASSERT_EQ(a.x.size(), size_t((DH + 1) * DNX));
    }
  }
}

TEST(IlqrDrivingFixture, InitialCostMatchesInDouble) {
  const DrivingTask::Params p{};
  for (const auto& c : driving_cases()) {
    std::vector<double> u(DH * DNU), x((DH + 1) * DNX);
    const double J = host::rollout<DrivingTask, double>(p, c.x0.data(), c.ref.data(), c.u0.data(), u.data(), x.data());
    EXPECT_NEAR(J, c.initial_cost, 1e-10 * c.initial_cost);
    // The fixture's initial controls are already forward-simulated, so the rollout keeps them.
    EXPECT_ALLCLOSE(u, c.u0, (Tol{1e-12, 1e-12}));
  }
}

// Double: cost within 1e-6 relative (fixtures/README.md). Controls and states: 1e-6 relative with
// an absolute floor of 1e-6 (controls cross zero; the reference's arithmetic differs from ours in
// summation order and inverse formula only, so this is still tight).
TEST(IlqrDrivingFixture, MatchesNuplanIteratesInDouble) {
  const DrivingTask::Params p{};
  const auto& cases = driving_cases();
  for (int ai = 0; ai < 4; ++ai) {
    double w_cost = 0, w_u = 0, w_x = 0;
    int n = 0;
    for (size_t ci = 0; ci < cases.size(); ++ci) {
      const auto& c = cases[ci];
      const auto& a = c.after[ai];
      n = a.n;
      IlqrOptions opt;
      opt.iterations = a.n;
      std::vector<double> u = c.u0, x((DH + 1) * DNX);
      double J = 0;
      const int it = host::ilqr_solve<DrivingTask, double>(p, opt, {}, c.x0.data(), c.ref.data(), u.data(), x.data(), &J);
      EXPECT_EQ(it, a.n);
      SCOPED_TRACE("problem " + std::to_string(ci) + ", " + std::to_string(a.n) + " iterations");
      EXPECT_NEAR(J, a.cost, 1e-6 * a.cost);
      EXPECT_ALLCLOSE(u, a.u, (Tol{1e-6, 1e-6}));
      EXPECT_ALLCLOSE(x, a.x, (Tol{1e-6, 1e-6}));
      w_cost = std::max(w_cost, std::fabs(J - a.cost) / a.cost);
      w_u = std::max(w_u, worst_rel(u.data(), a.u.data(), u.size(), 1.0));
      w_x = std::max(w_x, worst_rel(x.data(), a.x.data(), x.size(), 1.0));
    }
    std::cout << "[ driving double, " << n << " it ] worst rel err: cost " << w_cost << ", controls " << w_u
              << ", states " << w_x << " (controls/states relative to max(|e|, 1))\n";
  }
}

// Float: the same solve in float32 from the rounded inputs. The bounds are about 10x the worst
// error seen (see the printed figures), far below any algorithmic difference: one iteration changes
// the cost by 10-90% on these problems.
TEST(IlqrDrivingFixture, MatchesNuplanIteratesInFloat) {
  const DrivingTask::Params p{};
  const auto& cases = driving_cases();
  const Tol cost_tol{0, 1e-4}, traj_tol{1e-4, 1e-4};
  for (int ai = 0; ai < 4; ++ai) {
    double w_cost = 0, w_u = 0, w_x = 0;
    int n = 0;
    for (size_t ci = 0; ci < cases.size(); ++ci) {
      const auto& c = cases[ci];
      const auto& a = c.after[ai];
      n = a.n;
      IlqrOptions opt;
      opt.iterations = a.n;
      std::vector<float> x0(c.x0.begin(), c.x0.end()), ref(c.ref.begin(), c.ref.end()), u(c.u0.begin(), c.u0.end());
      std::vector<float> x((DH + 1) * DNX);
      float J = 0;
      host::ilqr_solve<DrivingTask, float>(p, opt, {}, x0.data(), ref.data(), u.data(), x.data(), &J);
      SCOPED_TRACE("problem " + std::to_string(ci) + ", " + std::to_string(a.n) + " iterations");
      EXPECT_TRUE(test::allclose(&J, &a.cost, 1, cost_tol));
      EXPECT_ALLCLOSE(u, a.u, traj_tol);
      EXPECT_ALLCLOSE(x, a.x, traj_tol);
      const std::vector<double> ud(u.begin(), u.end()), xd(x.begin(), x.end());
      w_cost = std::max(w_cost, std::fabs(J - a.cost) / a.cost);
      w_u = std::max(w_u, worst_rel(ud.data(), a.u.data(), ud.size(), 1.0));
      w_x = std::max(w_x, worst_rel(xd.data(), a.x.data(), xd.size(), 1.0));
    }
    std::cout << "[ driving float, " << n << " it ] worst rel err: cost " << w_cost << ", controls " << w_u
              << ", states " << w_x << " (bounds: cost 1e-4 rel, controls/states 1e-4 abs + 1e-4 rel)\n";
  }
}

// ---------------------------------------------------------------------------------------------
// 2. LQR vs a dense KKT solve.

constexpr int LNX = 3, LNU = 2, LH = 8;
using Lq = test::LqTask<LNX, LNU, LH>;

//! LqTask plus a cross term u^T Nc (x - r) in each stage cost, to check the N = lux/2 terms.
struct LqCrossTask : Lq {
  struct Params : Lq::Params { double Nc[NU * NX] = {}; };
  template <class S> static S stage_cost(const Params& p, int t, const S* x, const S* u, const S* r) {
    S c = Lq::stage_cost<S>(p, t, x, u, r);
    for (int j = 0; j < NU; ++j)
      for (int i = 0; i < NX; ++i) c = c + S(p.Nc[j * NX + i]) * u[j] * (x[i] - r[i]);
    return c;
  }
  template <class S> static void stage_cost_derivatives(const Params& p, int t, const S* x, const S* u, const S* r,
                                                        S* lx, S* lu, S* lxx, S* luu, S* lux) {
    Lq::stage_cost_derivatives<S>(p, t, x, u, r, lx, lu, lxx, luu, lux);
    for (int j = 0; j < NU; ++j)
      for (int i = 0; i < NX; ++i) {
        lx[i] = lx[i] + S(p.Nc[j * NX + i]) * u[j];
        lu[j] = lu[j] + S(p.Nc[j * NX + i]) * (x[i] - r[i]);
        lux[j * NX + i] = S(p.Nc[j * NX + i]);
      }
  }
};

//! A random LQ instance: mildly unstable A, full-rank B, Q, Qf PSD, R PD, bounds far away.
void random_lq(TestRng& rng, Lq::Params& p, double* x0 /*(NX)*/, double* ref /*((H+1),NX)*/) {
  for (int i = 0; i < LNX; ++i)
    for (int j = 0; j < LNX; ++j) p.A[i * LNX + j] = (i == j ? 1.0 : 0.0) + 0.2 * rng.normal();
  for (int i = 0; i < LNX * LNU; ++i) p.B[i] = rng.normal();
  auto spd = [&](double* M, int n, double shift) {
    Eigen::MatrixXd L(n, n);
    for (int i = 0; i < n * n; ++i) L(i) = rng.normal();
    const Eigen::MatrixXd S = L * L.transpose() / n + shift * Eigen::MatrixXd::Identity(n, n);
    for (int i = 0; i < n; ++i) for (int j = 0; j < n; ++j) M[i * n + j] = S(i, j);
  };
  spd(p.Q, LNX, 0.1);
  spd(p.R, LNU, 0.5);
  spd(p.Qf, LNX, 0.5);
  for (int j = 0; j < LNU; ++j) { p.lb[j] = -1e12; p.ub[j] = 1e12; }
  for (int i = 0; i < LNX; ++i) x0[i] = 2.0 * rng.normal();
  for (int i = 0; i < (LH + 1) * LNX; ++i) ref[i] = rng.normal();
}

//! Minimizes sum_t l(x_t, u_t) + l_H(x_H) subject to x_0 = x0, x_{t+1} = A x_t + B u_t by one dense
//! KKT solve over z = (x_0..x_H, u_0..u_{H-1}); Nc (NU,NX) is the cross weight (may be null).
void kkt_solve(const Lq::Params& p, const double* Nc, const double* x0, const double* ref, double* u_opt /*(H,NU)*/,
               double* x_opt /*((H+1),NX)*/) {
  const int nxs = (LH + 1) * LNX, nz = nxs + LH * LNU, nc = nxs;
  auto xi = [](int t, int i) { return t * LNX + i; };
  auto ui = [&](int t, int j) { return nxs + t * LNU + j; };
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(nz, nz), C = Eigen::MatrixXd::Zero(nc, nz);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(nz), d = Eigen::VectorXd::Zero(nc);
  for (int t = 0; t <= LH; ++t) {
    const double* W = t < LH ? p.Q : p.Qf;
    for (int i = 0; i < LNX; ++i)
      for (int k = 0; k < LNX; ++k) {
        G(xi(t, i), xi(t, k)) = W[i * LNX + k];
        g(xi(t, i)) -= W[i * LNX + k] * ref[t * LNX + k];
      }
  }
  for (int t = 0; t < LH; ++t)
    for (int j = 0; j < LNU; ++j) {
      for (int k = 0; k < LNU; ++k) G(ui(t, j), ui(t, k)) = p.R[j * LNU + k];
      if (Nc)
        for (int i = 0; i < LNX; ++i) {
          G(ui(t, j), xi(t, i)) = G(xi(t, i), ui(t, j)) = Nc[j * LNX + i];
          g(ui(t, j)) -= Nc[j * LNX + i] * ref[t * LNX + i];
        }
    }
  for (int i = 0; i < LNX; ++i) { C(i, xi(0, i)) = 1; d(i) = x0[i]; }
  for (int t = 0; t < LH; ++t)
    for (int i = 0; i < LNX; ++i) {
      const int row = (t + 1) * LNX + i;
      C(row, xi(t + 1, i)) = 1;
      for (int k = 0; k < LNX; ++k) C(row, xi(t, k)) = -p.A[i * LNX + k];
      for (int j = 0; j < LNU; ++j) C(row, ui(t, j)) = -p.B[i * LNU + j];
    }
  Eigen::MatrixXd KKT = Eigen::MatrixXd::Zero(nz + nc, nz + nc);
  KKT.topLeftCorner(nz, nz) = G;
  KKT.topRightCorner(nz, nc) = C.transpose();
  KKT.bottomLeftCorner(nc, nz) = C;
  Eigen::VectorXd rhs(nz + nc);
  rhs << -g, d;
  const Eigen::VectorXd sol = KKT.fullPivLu().solve(rhs);
  for (int i = 0; i < nxs; ++i) x_opt[i] = sol(i);
  for (int i = 0; i < LH * LNU; ++i) u_opt[i] = sol(nxs + i);
}

IlqrOptions no_trust_region(int iterations) {
  IlqrOptions o;
  o.iterations = iterations;
  o.state_trust_region.assign(LNX, 0.0);
  o.input_trust_region.assign(LNU, 0.0);
  return o;
}

TEST(IlqrLq, OneIterationWithoutTrustRegionIsTheKktOptimum) {
  TestRng rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    Lq::Params p;
    double x0[LNX], ref[(LH + 1) * LNX], u_kkt[LH * LNU], x_kkt[(LH + 1) * LNX];
    random_lq(rng, p, x0, ref);
    kkt_solve(p, nullptr, x0, ref, u_kkt, x_kkt);
    double u_scratch[LH * LNU];
    const double J_kkt = host::rollout<Lq, double>(p, x0, ref, u_kkt, u_scratch, x_kkt);
    // From zero and from large random guesses: the LQ model is exact, so one full step lands on it.
    for (int guess = 0; guess < 3; ++guess) {
      double u[LH * LNU], x[(LH + 1) * LNX], J = 0;
      for (double& v : u) v = guess == 0 ? 0.0 : 10.0 * rng.normal();
      const int it = host::ilqr_solve<Lq, double>(p, no_trust_region(1), {}, x0, ref, u, x, &J);
      EXPECT_EQ(it, 1);
      EXPECT_TRUE(test::allclose(u, u_kkt, LH * LNU, Tol{1e-9, 1e-9}));
      EXPECT_TRUE(test::allclose(x, x_kkt, (LH + 1) * LNX, Tol{1e-9, 1e-9}));
      EXPECT_NEAR(J, J_kkt, 1e-10 * std::fabs(J_kkt) + 1e-12);
    }
  }
}

TEST(IlqrLq, CrossTermIsHandled) {
  TestRng rng(12);
  for (int trial = 0; trial < 20; ++trial) {
    LqCrossTask::Params p;
    double x0[LNX], ref[(LH + 1) * LNX], u_kkt[LH * LNU], x_kkt[(LH + 1) * LNX];
    random_lq(rng, p, x0, ref);
    // Keep [[Q, Nc^T], [Nc, R]] positive definite: Nc small against the eigenvalue floors of Q and R.
    for (double& v : p.Nc) v = 0.05 * rng.normal();
    kkt_solve(p, p.Nc, x0, ref, u_kkt, x_kkt);
    double u[LH * LNU], x[(LH + 1) * LNX], J = 0;
    for (double& v : u) v = 3.0 * rng.normal();
    host::ilqr_solve<LqCrossTask, double>(p, no_trust_region(1), {}, x0, ref, u, x, &J);
    EXPECT_TRUE(test::allclose(u, u_kkt, LH * LNU, Tol{1e-9, 1e-9}));
    EXPECT_TRUE(test::allclose(x, x_kkt, (LH + 1) * LNX, Tol{1e-9, 1e-9}));
    // The KKT point is where the cross-term cost is stationary; dropping lux would miss it.
    double u_plain[LH * LNU], x_plain[(LH + 1) * LNX], J_plain = 0;
    for (int i = 0; i < LH * LNU; ++i) u_plain[i] = 0.0;
    host::ilqr_solve<Lq, double>(p, no_trust_region(1), {}, x0, ref, u_plain, x_plain, &J_plain);
    double diff = 0;
    for (int i = 0; i < LH * LNU; ++i) diff = std::max(diff, std::fabs(u_plain[i] - u_kkt[i]));
    EXPECT_GT(diff, 1e-6) << "the cross term should move the optimum";
  }
}

// With the trust region on, each iteration minimizes J(u + du) + dz^T Q_tr dz + du^T R_tr du exactly
// (the model is exact for LQ and du = 0 is feasible), so J never increases and tends to J*.
TEST(IlqrLq, TrustRegionDescendsMonotonicallyToTheOptimum) {
  TestRng rng(13);
  for (int trial = 0; trial < 10; ++trial) {
    Lq::Params p;
    double x0[LNX], ref[(LH + 1) * LNX], u_kkt[LH * LNU], x_kkt[(LH + 1) * LNX], scratch[LH * LNU];
    random_lq(rng, p, x0, ref);
    kkt_solve(p, nullptr, x0, ref, u_kkt, x_kkt);
    const double J_star = host::rollout<Lq, double>(p, x0, ref, u_kkt, scratch, x_kkt);
    double u0[LH * LNU];
    for (double& v : u0) v = 5.0 * rng.normal();
    double J_prev = host::rollout<Lq, double>(p, x0, ref, u0, scratch, x_kkt);
    const double gap0 = J_prev - J_star;
    ASSERT_GT(gap0, 0);
    double J = 0;
    for (int n = 1; n <= 200; ++n) {
      double u[LH * LNU], x[(LH + 1) * LNX];
      std::memcpy(u, u0, sizeof(u));
      IlqrOptions opt;  // trust region all ones (nuPlan's default)
      opt.iterations = n;
      host::ilqr_solve<Lq, double>(p, opt, {}, x0, ref, u, x, &J);
      ASSERT_LE(J, J_prev + 1e-12 * std::fabs(J_prev)) << "trial " << trial << ", iteration " << n;
      ASSERT_GE(J, J_star - 1e-10 * std::fabs(J_star));
      J_prev = J;
    }
    EXPECT_LT(J - J_star, 1e-6 * gap0) << "trial " << trial;
  }
}

// ---------------------------------------------------------------------------------------------
// 3. Sampled driving problems.

// What is asserted, and why: every output is finite and feasible (applied inputs inside the boxes,
// steering inside its limit); the cost after 2 iterations is below the initial cost on nearly all
// problems; and the cost after 20 is at most the cost after 2 on a large majority. iLQR here takes
// full steps with no line search on a non-convex problem (heading wrap, tan(delta), clipping), so
// neither is guaranteed per problem. Measured on these 1200 problems: J_2 <= J_0 on 97.8%, J_20 <=
// J_2 on 99.8%; the bounds sit below that, yet a real regression (a sign error, a dropped term)
// fails them. J_2 > J_0 happens where the initial guess already tracks well and a full step
// overshoots.
TEST(IlqrDrivingSampled, FiniteFeasibleAndMostlyImproving) {
  const DrivingTask::Params p{};
  TestRng rng(2024);
  const int n_problems = 1200;
  int improved_2 = 0, improved_20 = 0;
  double worst_ratio = 0;
  for (int k = 0; k < n_problems; ++k) {
    const DrivingProblem pr = sample_driving_problem(rng, p);
    double scratch_u[DH * DNU], scratch_x[(DH + 1) * DNX];
    const double J0 = host::rollout<DrivingTask, double>(p, pr.x0, pr.ref, pr.u0, scratch_u, scratch_x);
    double J_by[2] = {0, 0};
    const int iters[2] = {2, 20};
    for (int s = 0; s < 2; ++s) {
      IlqrOptions opt;
      opt.iterations = iters[s];
      double u[DH * DNU], x[(DH + 1) * DNX], J = 0;
      std::memcpy(u, pr.u0, sizeof(u));
      host::ilqr_solve<DrivingTask, double>(p, opt, {}, pr.x0, pr.ref, u, x, &J);
      ASSERT_TRUE(std::isfinite(J)) << "problem " << k;
      ASSERT_TRUE(host::all_finite(u, DH * DNU) && host::all_finite(x, (DH + 1) * DNX)) << "problem " << k;
      for (int t = 0; t < DH; ++t) {
        ASSERT_LE(std::fabs(u[t * DNU + 0]), p.max_accel) << "problem " << k;
        ASSERT_LE(std::fabs(u[t * DNU + 1]), p.max_steering_rate * (1 + 1e-12)) << "problem " << k;
      }
      for (int t = 0; t <= DH; ++t) ASSERT_LE(std::fabs(x[t * DNX + 4]), p.max_steering_angle);
      J_by[s] = J;
    }
    improved_2 += J_by[0] <= J0;
    improved_20 += J_by[1] <= J_by[0] * (1 + 1e-12);
    worst_ratio = std::max(worst_ratio, J_by[1] / J_by[0]);
  }
  const double f2 = double(improved_2) / n_problems, f20 = double(improved_20) / n_problems;
  std::cout << "[ driving sampled ] " << n_problems << " problems: J_2 <= J_0 on " << f2 << ", J_20 <= J_2 on " << f20
            << ", worst J_20/J_2 " << worst_ratio << "\n";
  EXPECT_GE(f2, 0.95);
  EXPECT_GE(f20, 0.98);
}

// ---------------------------------------------------------------------------------------------
// 4. Every built-in task: finite outputs, the returned cost is the returned trajectory's, and the
// returned states are the forward simulation of the returned controls.

template <class Task, class S>
void check_task(const S* x0, const S* ref, const S* u_init, int iterations) {
  constexpr int NX = Task::NX, NU = Task::NU, H = Task::H;
  const typename Task::Params p{};
  IlqrOptions opt;
  opt.iterations = iterations;
  std::vector<S> u(u_init, u_init + H * NU), x((H + 1) * NX);
  S J = 0;
  const int it = host::ilqr_solve<Task, S>(p, opt, {}, x0, ref, u.data(), x.data(), &J);
  EXPECT_EQ(it, iterations);
  ASSERT_TRUE(km::isfinite(J)) << Task::kName;
  ASSERT_TRUE(host::all_finite(u.data(), H * NU)) << Task::kName;
  ASSERT_TRUE(host::all_finite(x.data(), (H + 1) * NX)) << Task::kName;
  EXPECT_EQ(J, (host::trajectory_cost<Task, S>(p, x.data(), u.data(), ref))) << Task::kName;
  std::vector<S> ua(H * NU), xr((H + 1) * NX);
  host::rollout<Task, S>(p, x0, ref, u.data(), ua.data(), xr.data());
  EXPECT_ALLCLOSE(xr, x, (Tol{1e-5, 1e-5}));
}

template <class S>
void check_all_tasks(int iterations) {
  {
    const S x0[4] = {S(0.2), S(0), S(2.8), S(0)};  // near hanging down, theta = 0 upright
    S ref[10 * 4] = {};
    S u[9] = {};
    for (int t = 0; t < 9; ++t) u[t] = S(t % 2 ? 2 : -2);
    check_task<CartpoleTask, S>(x0, ref, u, iterations);
  }
  {
    const S x0[6] = {S(0.3), S(-0.5), S(0.1), S(-0.05), S(0.2), S(-0.1)};
    S ref[11 * 6] = {};
    S u[10 * 2];
    for (int t = 0; t < 20; ++t) u[t] = S(0.3 * std::sin(0.7 * t));
    check_task<ReacherTask, S>(x0, ref, u, iterations);
  }
  {
    const S x0[1] = {S(0)};
    S ref[6] = {};
    S u[5] = {S(0.3), S(0.3), S(0.3), S(0.3), S(0.3)};
    check_task<ToyTask, S>(x0, ref, u, iterations);
  }
  {
    const auto& c = driving_cases()[0];
    std::vector<S> x0(c.x0.begin(), c.x0.end()), ref(c.ref.begin(), c.ref.end()), u(c.u0.begin(), c.u0.end());
    check_task<DrivingTask, S>(x0.data(), ref.data(), u.data(), iterations);
  }
}

TEST(IlqrTasks, EveryBuiltInTaskDouble) {
  for (int n : {1, 2, 20}) check_all_tasks<double>(n);
}
TEST(IlqrTasks, EveryBuiltInTaskFloat) {
  for (int n : {1, 2, 20}) check_all_tasks<float>(n);
}

// ---------------------------------------------------------------------------------------------
// 5. Determinism, independence, and the loop's contract.

TEST(IlqrDeterminism, SameInputsSameBitsInAnyOrderAndThread) {
  const DrivingTask::Params p{};
  TestRng rng(7);
  const int n = 64;
  std::vector<DrivingProblem> probs;
  for (int k = 0; k < n; ++k) probs.push_back(sample_driving_problem(rng, p));
  IlqrOptions opt;
  opt.iterations = 5;
  auto solve_one = [&](int k, double* u, double* x, double* J) {
    std::memcpy(u, probs[k].u0, sizeof(probs[k].u0));
    host::ilqr_solve<DrivingTask, double>(p, opt, {}, probs[k].x0, probs[k].ref, u, x, J);
  };
  std::vector<double> u1(n * DH * DNU), x1(n * (DH + 1) * DNX), J1(n);
  std::vector<double> u2(u1.size()), x2(x1.size()), J2(n), u3(u1.size()), x3(x1.size()), J3(n);
  for (int k = 0; k < n; ++k) solve_one(k, &u1[k * DH * DNU], &x1[k * (DH + 1) * DNX], &J1[k]);
  for (int k = n - 1; k >= 0; --k) solve_one(k, &u2[k * DH * DNU], &x2[k * (DH + 1) * DNX], &J2[k]);
#pragma omp parallel for schedule(dynamic)
  for (int k = 0; k < n; ++k) solve_one(k, &u3[k * DH * DNU], &x3[k * (DH + 1) * DNX], &J3[k]);
  EXPECT_EQ(0, std::memcmp(u1.data(), u2.data(), u1.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(x1.data(), x2.data(), x1.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(J1.data(), J2.data(), J1.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(u1.data(), u3.data(), u1.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(x1.data(), x3.data(), x1.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(J1.data(), J3.data(), J1.size() * sizeof(double)));
}

TEST(IlqrLoop, PassedDeadlineStopsAfterOneFullIteration) {
  const DrivingTask::Params p{};
  const auto& c = driving_cases()[3];
  IlqrOptions opt;
  opt.iterations = 20;
  host::CandidateContext ctx;
  ctx.deadline.active = true;
  ctx.deadline.at = std::chrono::steady_clock::now();  // already passed
  std::vector<double> u = c.u0, x((DH + 1) * DNX), u1 = c.u0, x1((DH + 1) * DNX);
  double J = 0, J1 = 0;
  EXPECT_EQ(1, (host::ilqr_solve<DrivingTask, double>(p, opt, ctx, c.x0.data(), c.ref.data(), u.data(), x.data(), &J)));
  opt.iterations = 1;
  host::ilqr_solve<DrivingTask, double>(p, opt, {}, c.x0.data(), c.ref.data(), u1.data(), x1.data(), &J1);
  EXPECT_EQ(J, J1);
  EXPECT_EQ(u, u1);
  EXPECT_EQ(x, x1);
}

TEST(IlqrLoop, AlwaysAtLeastOneIteration) {
  const DrivingTask::Params p{};
  const auto& c = driving_cases()[0];
  IlqrOptions opt;
  opt.iterations = 0;
  std::vector<double> u = c.u0, x((DH + 1) * DNX);
  double J = 0;
  EXPECT_EQ(1, (host::ilqr_solve<DrivingTask, double>(p, opt, {}, c.x0.data(), c.ref.data(), u.data(), x.data(), &J)));
  EXPECT_NEAR(J, c.after[0].cost, 1e-6 * c.after[0].cost);
}

TEST(IlqrLoop, TrustRegionWeightsAreUsedAndChecked) {
  const DrivingTask::Params p{};
  const auto& c = driving_cases()[0];
  std::vector<double> u = c.u0, x((DH + 1) * DNX);
  double J_default = 0, J_explicit = 0, J_other = 0;
  IlqrOptions opt;
  host::ilqr_solve<DrivingTask, double>(p, opt, {}, c.x0.data(), c.ref.data(), u.data(), x.data(), &J_default);
  opt.state_trust_region.assign(DNX, 1.0);
  opt.input_trust_region.assign(DNU, 1.0);
  u = c.u0;
  host::ilqr_solve<DrivingTask, double>(p, opt, {}, c.x0.data(), c.ref.data(), u.data(), x.data(), &J_explicit);
  EXPECT_EQ(J_default, J_explicit);  // empty means all ones
  opt.input_trust_region = {10.0, 10.0};
  u = c.u0;
  host::ilqr_solve<DrivingTask, double>(p, opt, {}, c.x0.data(), c.ref.data(), u.data(), x.data(), &J_other);
  EXPECT_NE(J_default, J_other);
  opt.state_trust_region = {1.0, 1.0};
  u = c.u0;
  EXPECT_THROW((host::ilqr_solve<DrivingTask, double>(p, opt, {}, c.x0.data(), c.ref.data(), u.data(), x.data(),
                                                      &J_other)),
               miso::Error);
}

}  // namespace
}  // namespace miso
