// Tests of miso/solvers/boxddp.hpp: parity with the reference box-DDP (shared/fixtures/
// cartpole_boxddp.json, made by the paper's mpc.pytorch), LQR and box-QP instances against dense
// solves in double, the "never worse than the initial guess" guarantee on random cart-poles, every
// built-in task, and determinism.
#include "miso/solvers/boxddp.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "common/allclose.hpp"
#include "common/fixtures.hpp"
#include "common/lq_task.hpp"
#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "kernels/tasks/reacher.hpp"
#include "kernels/tasks/toy.hpp"

namespace miso::test {
namespace {

using host::boxddp_solve;
using host::CandidateContext;

BoxDdpOptions boxddp_options(int iterations, int max_linesearch_iter) {
  BoxDdpOptions o;
  o.iterations = iterations;
  o.max_linesearch_iter = max_linesearch_iter;
  return o;
}

//! One solve's outputs, sized for Task.
template <class Task, class S>
struct Solution {
  std::vector<S> u, x;
  S cost = S(0), initial_cost = S(0);
  int iterations = 0;
};

//! Solves from u0 (H,NU), also recording the initial guess's cost.
template <class Task, class S>
Solution<Task, S> solve(const typename Task::Params& p, const BoxDdpOptions& opt, const std::vector<S>& x0,
                        const std::vector<S>& ref, const std::vector<S>& u0) {
  Solution<Task, S> s;
  s.u = u0;
  s.x.assign((Task::H + 1) * Task::NX, S(0));
  std::vector<S> ua(u0.size()), xa(s.x.size());
  s.initial_cost = host::rollout<Task, S>(p, x0.data(), ref.data(), u0.data(), ua.data(), xa.data());
  s.iterations = boxddp_solve<Task, S>(p, opt, CandidateContext{}, x0.data(), ref.data(), s.u.data(), s.x.data(), &s.cost);
  return s;
}

// ---------------------------------------------------------------------------------------------
// 1. Fixture parity (cart-pole).

struct CartpoleCase {
  std::vector<double> x0, ref, u0;
};

CartpoleCase cartpole_case(const nlohmann::json& pr) {
  CartpoleCase c;
  c.x0 = pr["state"].get<std::vector<double>>();
  const auto goal = pr["goal"].get<std::vector<double>>();
  for (int t = 0; t <= CartpoleTask::H; ++t) c.ref.insert(c.ref.end(), goal.begin(), goal.end());
  for (const auto& row : pr["initial_controls"]) c.u0.push_back(row[0].get<double>());
  return c;
}

template <class S>
std::vector<S> cast(const std::vector<double>& v) { return std::vector<S>(v.begin(), v.end()); }

std::vector<double> flatten(const nlohmann::json& rows) {
  std::vector<double> out;
  for (const auto& r : rows) for (const auto& v : r) out.push_back(v.get<double>());
  return out;
}

//! The one fixture problem whose final cost amplifies rounding ~1000x more than the others: its 10th
//! oracle iteration takes a step of norm 13 from J = 7.66 to 2.66, so the float32 reference, our float
//! and our double paths land 1e-4..4e-4 apart (same line-search decisions and clamped sets throughout;
//! only the continuous values drift). BoxDdpFixture.OracleProblem1IsRoundingSensitive measures it.
bool rounding_sensitive(const std::string& mode, size_t problem) { return mode == "oracle" && problem == 1; }

template <class S>
Solution<CartpoleTask, S> solve_fixture(const nlohmann::json& pr, const std::string& mode) {
  const auto& expect = pr[mode];
  const CartpoleCase c = cartpole_case(pr);
  return solve<CartpoleTask, S>(CartpoleTask::Params{},
                                boxddp_options(expect["iterations"], expect["max_linesearch_iter"]),
                                cast<S>(c.x0), cast<S>(c.ref), cast<S>(c.u0));
}

template <class S>
void check_fixture(const std::string& mode) {
  const auto fx = load_fixture_json("cartpole_boxddp.json");
  ASSERT_EQ(fx["problems"].size(), 12u);
  double worst_cost = 0, worst_u = 0, worst_x = 0;
  int n_tight = 0;
  for (size_t i = 0; i < fx["problems"].size(); ++i) {
    const auto& pr = fx["problems"][i];
    const auto& expect = pr[mode];
    const auto s = solve_fixture<S>(pr, mode);
    SCOPED_TRACE(::testing::Message() << mode << " problem " << i);
    const double e_cost = expect["cost"].get<double>();
    const std::vector<double> e_u = flatten(expect["controls"]), e_x = flatten(expect["states"]);
    // Costs: the fixture's stated agreement (fixtures/README.md), 1e-3 on the one problem above.
    const double cost_rel = rounding_sensitive(mode, i) ? 1e-3 : 1e-4;
    EXPECT_TRUE(allclose(&s.cost, &e_cost, 1, Tol{0, cost_rel}));
    // Controls (bound 5.5) and states: float rounding amplified by up to 10 iterations of large steps;
    // measured worst 3.6e-4 (controls) and 4.8e-4 (states), on the problem above.
    EXPECT_ALLCLOSE(s.u, e_u, (Tol{1e-3, 1e-3}));
    EXPECT_ALLCLOSE(s.x, e_x, (Tol{1e-3, 1e-3}));
    const double rel = std::fabs(s.cost - e_cost) / std::fabs(e_cost);
    n_tight += rel < 1e-6;
    if (!rounding_sensitive(mode, i)) worst_cost = std::max(worst_cost, rel);
    for (size_t j = 0; j < e_u.size(); ++j) worst_u = std::max(worst_u, std::fabs(s.u[j] - e_u[j]));
    for (size_t j = 0; j < e_x.size(); ++j)
      worst_x = std::max(worst_x, std::fabs(s.x[j] - e_x[j]) / std::max(1.0, std::fabs(e_x[j])));
  }
  // The same algorithm agrees far inside the stated tolerance: 10 or 11 of 12 costs to 1e-6 (measured).
  EXPECT_GE(n_tight, 10);
  std::cout << "  [" << mode << ", " << (sizeof(S) == 4 ? "float" : "double") << "] worst cost rel err " << worst_cost
            << " (excluding the rounding-sensitive problem), costs within 1e-6: " << n_tight
            << "/12, worst control abs err " << worst_u << ", worst state err (rel, abs below 1) " << worst_x << "\n";
}

TEST(BoxDdpFixture, OracleProblem1IsRoundingSensitive) {
  // Our own float and double solves of the exception differ by ~9e-5 relative; on every other
  // fixture problem (both modes) they differ by < 2e-6. That, not the algorithm, is why it gets 1e-3.
  const auto fx = load_fixture_json("cartpole_boxddp.json");
  for (const std::string mode : {"online", "oracle"}) {
    for (size_t i = 0; i < fx["problems"].size(); ++i) {
      const double cf = solve_fixture<float>(fx["problems"][i], mode).cost;
      const double cd = solve_fixture<double>(fx["problems"][i], mode).cost;
      const double spread = std::fabs(cf - cd) / cd;
      if (rounding_sensitive(mode, i)) EXPECT_GT(spread, 3e-5) << mode << " " << i;
      else EXPECT_LT(spread, 2e-6) << mode << " " << i;
    }
  }
}

TEST(BoxDdpFixture, OnlineFloat) { check_fixture<float>("online"); }
TEST(BoxDdpFixture, OnlineDouble) { check_fixture<double>("online"); }
TEST(BoxDdpFixture, OracleFloat) { check_fixture<float>("oracle"); }
TEST(BoxDdpFixture, OracleDouble) { check_fixture<double>("oracle"); }

// ---------------------------------------------------------------------------------------------
// The stage box QP alone: projected Newton against enumerating every active set (n = 3).

TEST(BoxDdpPnqp, MatchesActiveSetEnumeration) {
  using namespace host::boxddp_detail;
  constexpr int N = 3;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0, 1);
  int n_active = 0;
  for (int rep = 0; rep < 200; ++rep) {
    Eigen::Matrix3d M;
    for (int i = 0; i < 9; ++i) M.data()[i] = n01(rng);
    const Mat<double, N, N> H = M * M.transpose() + 0.05 * Eigen::Matrix3d::Identity();
    Vec<double, N> q, lo, hi;
    for (int i = 0; i < N; ++i) { q[i] = 2 * n01(rng); lo[i] = -std::fabs(n01(rng)); hi[i] = std::fabs(n01(rng)); }
    auto obj = [&](const Vec<double, N>& v) { return 0.5 * v.dot(H * v) + q.dot(v); };
    // Each entry free, at lo or at hi: the feasible candidate of least objective is the minimizer.
    Vec<double, N> best = Vec<double, N>::Zero();
    double best_obj = INFINITY;
    for (int code = 0; code < 27; ++code) {
      int state[N];
      for (int i = 0, c = code; i < N; ++i, c /= 3) state[i] = c % 3;  // 0 free, 1 lo, 2 hi
      Vec<double, N> v = Vec<double, N>::Zero();
      std::vector<int> fr;
      for (int i = 0; i < N; ++i) {
        if (state[i] == 1) v[i] = lo[i];
        if (state[i] == 2) v[i] = hi[i];
        if (state[i] == 0) fr.push_back(i);
      }
      if (!fr.empty()) {
        Eigen::MatrixXd Hff(fr.size(), fr.size());
        Eigen::VectorXd rhs(fr.size());
        for (size_t a = 0; a < fr.size(); ++a) {
          rhs[a] = -q[fr[a]];
          for (int j = 0; j < N; ++j)
            if (state[j] != 0) rhs[a] -= H(fr[a], j) * v[j];
          for (size_t b = 0; b < fr.size(); ++b) Hff(a, b) = H(fr[a], fr[b]);
        }
        const Eigen::VectorXd vf = Hff.ldlt().solve(rhs);
        for (size_t a = 0; a < fr.size(); ++a) v[fr[a]] = vf[a];
      }
      bool feasible = true;
      for (int i = 0; i < N; ++i) feasible = feasible && v[i] >= lo[i] - 1e-12 && v[i] <= hi[i] + 1e-12;
      if (feasible && obj(v) < best_obj) { best_obj = obj(v); best = v; }
    }
    const BoxQp<double, N> r = pnqp<double, N>(H, q, lo, hi, Vec<double, N>::Zero(), 50);
    SCOPED_TRACE(::testing::Message() << "problem " << rep);
    // The 1e-11 regularizer bounds the agreement; 1e-8 leaves room for the conditioning.
    EXPECT_TRUE(allclose(r.k.data(), best.data(), N, Tol{1e-8, 1e-8}));
    for (int i = 0; i < N; ++i) n_active += best[i] == lo[i] || best[i] == hi[i];
  }
  EXPECT_GT(n_active, 100);  // the bounds really are active
}

// ---------------------------------------------------------------------------------------------
// 2./3. Linear-quadratic instances against the dense QP over the stacked controls.

constexpr int kNx = 3, kNu = 2, kH = 8;
using Lq = LqTask<kNx, kNu, kH>;
using Dense = Eigen::MatrixXd;
using DenseVec = Eigen::VectorXd;

struct LqProblem {
  Lq::Params p;
  std::vector<double> x0, ref;
};

LqProblem random_lq(std::mt19937_64& rng, double bound) {
  std::normal_distribution<double> n01(0, 1);
  LqProblem pr;
  for (int i = 0; i < kNx; ++i)
    for (int j = 0; j < kNx; ++j) pr.p.A[i * kNx + j] = (i == j ? 1.0 : 0.0) + 0.2 * n01(rng);
  for (double& b : pr.p.B) b = 0.5 * n01(rng);
  Eigen::Matrix<double, kNx, kNx> M;
  for (int i = 0; i < kNx * kNx; ++i) M.data()[i] = n01(rng);
  const Eigen::Matrix<double, kNx, kNx> Q = M * M.transpose() + 0.1 * Eigen::Matrix<double, kNx, kNx>::Identity();
  for (int i = 0; i < kNx; ++i)
    for (int j = 0; j < kNx; ++j) { pr.p.Q[i * kNx + j] = Q(i, j); pr.p.Qf[i * kNx + j] = 3.0 * Q(i, j); }
  pr.p.R[0] = 0.3; pr.p.R[1] = 0.05; pr.p.R[2] = 0.05; pr.p.R[3] = 0.2;
  for (int j = 0; j < kNu; ++j) { pr.p.lb[j] = -bound; pr.p.ub[j] = bound; }
  for (int i = 0; i < kNx; ++i) pr.x0.push_back(2.0 * n01(rng));
  for (int i = 0; i < (kH + 1) * kNx; ++i) pr.ref.push_back(n01(rng));
  return pr;
}

//! J(u) = 1/2 u^T Hd u + gd^T u + const, from x_t = a_t + G_t u (the rollout written as a matrix).
void dense_qp(const LqProblem& pr, Dense& Hd, DenseVec& gd) {
  const int n = kH * kNu;
  Eigen::Map<const Eigen::Matrix<double, kNx, kNx, Eigen::RowMajor>> A(pr.p.A), Q(pr.p.Q), Qf(pr.p.Qf);
  Eigen::Map<const Eigen::Matrix<double, kNx, kNu, Eigen::RowMajor>> B(pr.p.B);
  Eigen::Map<const Eigen::Matrix<double, kNu, kNu, Eigen::RowMajor>> R(pr.p.R);
  Hd = Dense::Zero(n, n);
  gd = DenseVec::Zero(n);
  DenseVec a = Eigen::Map<const DenseVec>(pr.x0.data(), kNx);
  Dense G = Dense::Zero(kNx, n);
  for (int t = 0; t <= kH; ++t) {
    const auto W = t < kH ? Q : Qf;
    const DenseVec e = a - Eigen::Map<const DenseVec>(pr.ref.data() + t * kNx, kNx);
    Hd += G.transpose() * W * G;
    gd += G.transpose() * W * e;
    if (t == kH) break;
    Hd.block(t * kNu, t * kNu, kNu, kNu) += R;
    Dense Gn = A * G;
    Gn.block(0, t * kNu, kNx, kNu) += B;
    G = Gn;
    a = A * a;
  }
}

std::vector<double> random_controls(std::mt19937_64& rng, int n, double lo, double hi) {
  std::uniform_real_distribution<double> d(lo, hi);
  std::vector<double> u(n);
  for (double& v : u) v = d(rng);
  return u;
}

TEST(BoxDdpLq, WideBoundsReachTheClosedFormLqr) {
  std::mt19937_64 rng(7);
  for (int rep = 0; rep < 20; ++rep) {
    const LqProblem pr = random_lq(rng, 1e3);
    Dense Hd;
    DenseVec gd;
    dense_qp(pr, Hd, gd);
    const DenseVec u_star = Hd.ldlt().solve(-gd);
    const auto s = solve<Lq, double>(pr.p, boxddp_options(50, 10), pr.x0, pr.ref,
                                     random_controls(rng, kH * kNu, -3, 3));
    SCOPED_TRACE(::testing::Message() << "problem " << rep);
    // One exact Newton step solves an LQ problem; the 1e-11 regularizer and rounding remain.
    EXPECT_TRUE(allclose(s.u.data(), u_star.data(), kH * kNu, Tol{1e-8, 1e-8}));
    const double J_star = 0.5 * u_star.dot(Hd * u_star) + gd.dot(u_star);
    std::vector<double> ua(kH * kNu), xa((kH + 1) * kNx);
    const double J0 = host::rollout<Lq, double>(pr.p, pr.x0.data(), pr.ref.data(), std::vector<double>(kH * kNu, 0).data(),
                                                ua.data(), xa.data());
    const double J_expect = J0 + J_star;  // J(u*) = J(0) + quadratic model at u*
    EXPECT_TRUE(allclose(&s.cost, &J_expect, 1, Tol{1e-9, 1e-9}));
  }
}

//! The box QP's minimizer by projected gradient (step 1/L) run to a tiny projected-gradient residual.
DenseVec dense_box_qp(const Dense& Hd, const DenseVec& gd, const DenseVec& lo, const DenseVec& hi) {
  const double L = Eigen::SelfAdjointEigenSolver<Dense>(Hd).eigenvalues().maxCoeff();
  DenseVec u = DenseVec::Zero(gd.size());
  for (int it = 0; it < 2000000; ++it) {
    const DenseVec un = (u - (Hd * u + gd) / L).cwiseMax(lo).cwiseMin(hi);
    const double step = (un - u).norm();
    u = un;
    if (step < 1e-15) break;
  }
  return u;
}

TEST(BoxDdpLq, TightBoundsReachTheBoxQpMinimizer) {
  std::mt19937_64 rng(11);
  int n_active_total = 0;
  double worst_20 = 0;
  int n_converged_1 = 0;
  for (int rep = 0; rep < 20; ++rep) {
    const double bound = 0.25;
    const LqProblem pr = random_lq(rng, bound);
    Dense Hd;
    DenseVec gd;
    dense_qp(pr, Hd, gd);
    const int n = kH * kNu;
    const DenseVec u_star = dense_box_qp(Hd, gd, DenseVec::Constant(n, -bound), DenseVec::Constant(n, bound));
    // The reference solution must satisfy the box-QP optimality conditions to well below the tolerance.
    const DenseVec g = Hd * u_star + gd;
    const DenseVec proj = (u_star - g).cwiseMax(-bound).cwiseMin(bound) - u_star;
    ASSERT_LT(proj.norm(), 1e-10);
    for (int i = 0; i < n; ++i) n_active_total += std::fabs(std::fabs(u_star[i]) - bound) < 1e-12;

    const auto u0 = random_controls(rng, n, -bound, bound);
    for (int pnqp_iter : {20, 1}) {  // upstream mpc.pytorch's default, and the paper's setting
      BoxDdpOptions opt = boxddp_options(200, 10);
      opt.not_improved_lim = 1000;  // stop on the step norm only
      opt.pnqp_iter = pnqp_iter;
      const auto s = solve<Lq, double>(pr.p, opt, pr.x0, pr.ref, u0);
      double err = 0;
      for (int i = 0; i < n; ++i) err = std::max(err, std::fabs(s.u[i] - u_star[i]));
      if (pnqp_iter == 20) {
        // A fixed point of box-DDP on an LQ problem satisfies the box-QP KKT conditions (k = 0 makes
        // the backward pass's q_u the true gradient). Controls are <= 0.25; measured error 4e-12.
        SCOPED_TRACE(::testing::Message() << "problem " << rep << ", iterations " << s.iterations);
        EXPECT_TRUE(allclose(s.u.data(), u_star.data(), n, Tol{1e-9, 0}));
        worst_20 = std::max(worst_20, err);
      } else {
        // One projected-Newton iteration per stage (free set taken before its step) can stall: on
        // problem 3 the line search fails all 10 trials from iteration 8 on. The reference has the
        // same rule; here it only has to hold on most problems and never get worse.
        n_converged_1 += err < 1e-9;
        EXPECT_LE(s.cost, s.initial_cost + opt.best_cost_eps);
      }
    }
  }
  std::cout << "  box QP: worst control error " << worst_20 << " (pnqp_iter 20); " << n_converged_1
            << "/20 converged with pnqp_iter 1\n";
  EXPECT_GE(n_converged_1, 18);
  EXPECT_GT(n_active_total, 20 * 4);  // the bounds really are active
}

// ---------------------------------------------------------------------------------------------
// 4. Never worse than the initial guess, on random cart-poles (reference.md §5 sampling).

double round2(double v) { return std::round(v * 100.0) / 100.0; }

template <class S>
void check_cartpole_monotone(const BoxDdpOptions& opt, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto U = [&](double lo, double hi) { return round2(std::uniform_real_distribution<double>(lo, hi)(rng)); };
  const double pi = km::kPi;
  int n_improved = 0;
  for (int rep = 0; rep < 1000; ++rep) {
    const std::vector<double> x0 = {U(-2, 2), U(-1, 1), U(-pi / 2, pi / 2), U(-pi / 4, pi / 4)};
    const double goal = U(-2, 2);
    std::vector<double> ref;
    for (int t = 0; t <= CartpoleTask::H; ++t) ref.insert(ref.end(), {goal, 0, 0, 0});
    const auto u0 = random_controls(rng, CartpoleTask::H, -5.5, 5.5);
    const auto s = solve<CartpoleTask, S>(CartpoleTask::Params{}, opt, cast<S>(x0), cast<S>(ref), cast<S>(u0));
    ASSERT_TRUE(host::all_finite(s.u.data(), int(s.u.size())) && host::all_finite(s.x.data(), int(s.x.size())));
    // best may be replaced by an iterate up to best_cost_eps worse than it, so a chain could in
    // principle drift by iterations x eps; one eps is the stated guarantee and what holds here.
    ASSERT_LE(s.cost, s.initial_cost + S(opt.best_cost_eps)) << "problem " << rep;
    // The returned cost is the cost of the returned controls, bit for bit.
    std::vector<S> ua(s.u.size()), xa(s.x.size());
    const S J = host::rollout<CartpoleTask, S>(CartpoleTask::Params{}, cast<S>(x0).data(), cast<S>(ref).data(),
                                               s.u.data(), ua.data(), xa.data());
    ASSERT_EQ(J, s.cost) << "problem " << rep;
    ASSERT_EQ(0, std::memcmp(xa.data(), s.x.data(), xa.size() * sizeof(S))) << "problem " << rep;
    n_improved += s.cost < s.initial_cost;
  }
  EXPECT_GT(n_improved, 800);  // the solver does something (measured: 886..898 online, more for oracle)
}

TEST(BoxDdpCartpole, NeverWorseThanInitialGuessOnline) {
  check_cartpole_monotone<float>(boxddp_options(2, 1), 1);
  check_cartpole_monotone<double>(boxddp_options(2, 1), 2);
}
TEST(BoxDdpCartpole, NeverWorseThanInitialGuessOracle) {
  check_cartpole_monotone<float>(boxddp_options(10, 3), 3);
  check_cartpole_monotone<double>(boxddp_options(10, 3), 4);
}

// ---------------------------------------------------------------------------------------------
// 5. Every built-in task runs, stays finite and does not get worse.

template <class Task, class S, class MakeProblem>
void check_task(MakeProblem make, int n_problems) {
  std::mt19937_64 rng(5);
  const typename Task::Params p{};
  S lb[Task::NU], ub[Task::NU];
  Task::template control_bounds<S>(p, lb, ub);
  int n_improved = 0;
  for (const BoxDdpOptions& opt : {boxddp_options(2, 1), boxddp_options(10, 3)}) {
    for (int rep = 0; rep < n_problems; ++rep) {
      std::vector<double> x0, ref;
      make(rng, x0, ref);
      std::vector<S> u0(Task::H * Task::NU);
      for (int t = 0; t < Task::H; ++t)
        for (int j = 0; j < Task::NU; ++j)
          u0[t * Task::NU + j] = S(std::uniform_real_distribution<double>(lb[j], ub[j])(rng));
      const auto s = solve<Task, S>(p, opt, cast<S>(x0), cast<S>(ref), u0);
      SCOPED_TRACE(::testing::Message() << Task::kName << " problem " << rep << " iterations " << opt.iterations);
      ASSERT_TRUE(host::all_finite(s.u.data(), int(s.u.size())));
      ASSERT_TRUE(host::all_finite(s.x.data(), int(s.x.size())));
      ASSERT_TRUE(km::isfinite(s.cost));
      ASSERT_LE(s.cost, s.initial_cost + S(opt.best_cost_eps));
      n_improved += s.cost < s.initial_cost;
    }
  }
  EXPECT_GT(n_improved, n_problems);  // improves on most random guesses
}

TEST(BoxDdpTasks, Toy) {
  auto make = [](std::mt19937_64&, std::vector<double>& x0, std::vector<double>& ref) {
    x0 = {0.0};
    ref.assign(ToyTask::H + 1, 0.0);
  };
  check_task<ToyTask, float>(make, 50);
  check_task<ToyTask, double>(make, 50);
}

TEST(BoxDdpTasks, Reacher) {
  auto make = [](std::mt19937_64& rng, std::vector<double>& x0, std::vector<double>& ref) {
    auto U = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
    const double pi = km::kPi, th1 = U(-pi, pi), th2 = U(-160 * pi / 180, 160 * pi / 180);
    const double alpha = U(0, 2 * pi), r = U(0.05, 0.2);
    double finger[2];
    ReacherTask::finger<double>(ReacherTask::Params{}, th1, th2, finger);
    x0 = {th1, th2, r * std::sin(alpha) - finger[0], r * std::cos(alpha) - finger[1], 0, 0};
    ref.assign((ReacherTask::H + 1) * ReacherTask::NX, 0.0);
  };
  check_task<ReacherTask, float>(make, 50);
  check_task<ReacherTask, double>(make, 50);
}

TEST(BoxDdpTasks, Driving) {
  // A reference along an arc of random curvature at a constant speed, the car starting off it.
  auto make = [](std::mt19937_64& rng, std::vector<double>& x0, std::vector<double>& ref) {
    auto U = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
    const DrivingTask::Params p{};
    const double v = U(2, 12), kappa = U(-0.03, 0.03), delta = std::atan(kappa * p.wheelbase);
    ref.clear();
    for (int k = 0; k <= DrivingTask::H; ++k) {
      const double s = v * p.dt * k, h = kappa * s;
      const double px = std::fabs(kappa) > 1e-9 ? std::sin(h) / kappa : s;
      const double py = std::fabs(kappa) > 1e-9 ? (1 - std::cos(h)) / kappa : 0.0;
      ref.insert(ref.end(), {px, py, km::wrap_angle(h), v, delta});
    }
    x0 = {U(-1, 1), U(-1, 1), U(-0.2, 0.2), v + U(-2, 2), U(-0.1, 0.1)};
  };
  check_task<DrivingTask, float>(make, 30);
  check_task<DrivingTask, double>(make, 30);
}

TEST(BoxDdpDeadline, ExpiredDeadlineStopsAfterOneIteration) {
  const auto fx = load_fixture_json("cartpole_boxddp.json");
  const CartpoleCase c = cartpole_case(fx["problems"][0]);
  CandidateContext ctx;
  ctx.deadline.active = true;
  ctx.deadline.at = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  std::vector<double> u = c.u0, x((CartpoleTask::H + 1) * CartpoleTask::NX);
  double cost = 0;
  const int it = boxddp_solve<CartpoleTask, double>({}, boxddp_options(10, 3), ctx, c.x0.data(), c.ref.data(), u.data(),
                                                    x.data(), &cost);
  EXPECT_EQ(it, 1);
  const auto one = solve<CartpoleTask, double>({}, boxddp_options(1, 3), c.x0, c.ref, c.u0);
  EXPECT_EQ(cost, one.cost);
}

// ---------------------------------------------------------------------------------------------
// 6. Determinism and independence: the same candidate gives the same bits, whatever was solved before.

TEST(BoxDdpDeterminism, SameInputsSameBits) {
  const auto fx = load_fixture_json("cartpole_boxddp.json");
  const size_t n = fx["problems"].size();
  const BoxDdpOptions opt = boxddp_options(10, 3);
  std::vector<Solution<CartpoleTask, float>> first, second(n);
  for (size_t i = 0; i < n; ++i) {
    const CartpoleCase c = cartpole_case(fx["problems"][i]);
    first.push_back(solve<CartpoleTask, float>({}, opt, cast<float>(c.x0), cast<float>(c.ref), cast<float>(c.u0)));
  }
  for (size_t i = n; i-- > 0;) {  // reverse order, with the previous result as an unrelated solve in between
    const CartpoleCase c = cartpole_case(fx["problems"][i]);
    solve<CartpoleTask, float>({}, opt, cast<float>(c.x0), cast<float>(c.ref), first[(i + 1) % n].u);
    second[i] = solve<CartpoleTask, float>({}, opt, cast<float>(c.x0), cast<float>(c.ref), cast<float>(c.u0));
  }
  for (size_t i = 0; i < n; ++i) {
    EXPECT_EQ(0, std::memcmp(first[i].u.data(), second[i].u.data(), first[i].u.size() * sizeof(float))) << i;
    EXPECT_EQ(0, std::memcmp(first[i].x.data(), second[i].x.data(), first[i].x.size() * sizeof(float))) << i;
    EXPECT_EQ(0, std::memcmp(&first[i].cost, &second[i].cost, sizeof(float))) << i;
    EXPECT_EQ(first[i].iterations, second[i].iterations) << i;
  }
}

}  // namespace
}  // namespace miso::test
