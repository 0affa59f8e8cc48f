// Tests of miso/solvers/mppi.hpp against spec/reference.md §7.2 (pytorch_mppi): the λ → 0 and
// λ → ∞ limits, a hand-computed two-sample toy update, the reacher's online (3) and oracle (50)
// budgets, bounds on every task, multi-update and deadline behaviour, determinism and stream
// independence, and the sample loop on several OpenMP threads giving the one-thread bits. The noise is recomputed here straight from philox_normal with the index mapping
// documented in mppi.hpp, so a change of mapping fails these tests (and would break CPU/GPU parity).
#include "miso/solvers/mppi.hpp"

#include <gtest/gtest.h>

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <set>
#include <thread>
#include <vector>

#include "common/allclose.hpp"
#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "kernels/tasks/reacher.hpp"
#include "kernels/tasks/toy.hpp"
#include "miso/parallel.hpp"

namespace miso {
namespace {

using host::CandidateContext;
using test::Tol;
constexpr double kPi = km::kPi;

// ---- independent helpers (no code from mppi.hpp) ----------------------------------------------

//! The documented mapping, written out again: n = (k·H + t)·NU + j.
template <class Task>
double z_at(const MppiOptions& o, const CandidateContext& c, int update, int k, int t, int j) {
  return philox_normal(o.seed, c.problem_id, c.candidate, static_cast<uint32_t>(update),
                       static_cast<uint32_t>((k * Task::H + t) * Task::NU + j));
}

//! Reproducible uniforms for problem sampling: Philox on its own key, so no library RNG is involved.
struct Uniforms {
  uint32_t stream;
  uint32_t i = 0;
  double next(double lo, double hi) {
    const PhiloxCounter r = philox4x32_10(PhiloxCounter{{i++, stream, 0x5EED5EEDu, 0}}, PhiloxKey{{0xC0FFEEu, 0x1234u}});
    return lo + (hi - lo) * ((static_cast<double>(r.c[0]) + 0.5) / 4294967296.0);
  }
};

template <class Task>
struct Problem {
  std::vector<double> x0 = std::vector<double>(Task::NX), ref = std::vector<double>((Task::H + 1) * Task::NX),
                      u = std::vector<double>(Task::H * Task::NU);
};

//! reference.md §5 reacher instance: shoulder U(−π, π), wrist U(−160°, 160°), target angle U(0, 2π),
//! radius U(0.05, 0.20), target (r sin α, r cos α), at rest; to_target = target − finger(θ). The goal
//! row (target_x, target_y, 0, 0, 0, 0) is broadcast as the reference does (its cost ignores it).
Problem<ReacherTask> reacher_problem(const ReacherTask::Params& p, uint32_t id, double u_scale) {
  Problem<ReacherTask> pr;
  Uniforms rng{id};
  const double th1 = rng.next(-kPi, kPi), th2 = rng.next(-160.0 * kPi / 180.0, 160.0 * kPi / 180.0);
  const double alpha = rng.next(0, 2 * kPi), r = rng.next(0.05, 0.20);
  const double tx = r * std::sin(alpha), ty = r * std::cos(alpha);
  double f[2];
  ReacherTask::finger<double>(p, th1, th2, f);
  pr.x0 = {th1, th2, tx - f[0], ty - f[1], 0, 0};
  for (int t = 0; t <= ReacherTask::H; ++t) {
    double* row = pr.ref.data() + t * ReacherTask::NX;
    for (int i = 0; i < ReacherTask::NX; ++i) row[i] = 0;
    row[0] = tx; row[1] = ty;
  }
  for (double& v : pr.u) v = rng.next(-u_scale, u_scale);
  return pr;
}

//! reference.md §5 cart-pole instance (unrounded), goal (x_goal, 0, 0, 0) on every row.
Problem<CartpoleTask> cartpole_problem(uint32_t id, double u_scale) {
  Problem<CartpoleTask> pr;
  Uniforms rng{id};
  pr.x0 = {rng.next(-2, 2), rng.next(-1, 1), rng.next(-kPi / 2, kPi / 2), rng.next(-kPi / 4, kPi / 4)};
  const double xg = rng.next(-2, 2);
  for (int t = 0; t <= CartpoleTask::H; ++t) {
    double* row = pr.ref.data() + t * CartpoleTask::NX;
    row[0] = xg; row[1] = row[2] = row[3] = 0;
  }
  for (double& v : pr.u) v = rng.next(-u_scale, u_scale);
  return pr;
}

//! A driving instance: the car at the origin with a random heading, speed and steering, tracking a
//! straight reference at a different speed and a slightly different heading.
Problem<DrivingTask> driving_problem(const DrivingTask::Params& p, uint32_t id, const double* u_scale) {
  Problem<DrivingTask> pr;
  Uniforms rng{id};
  const double h = rng.next(-kPi, kPi);
  pr.x0 = {0, 0, h, rng.next(0, 15), rng.next(-0.3, 0.3)};
  const double v_ref = rng.next(0, 15), h_ref = h + rng.next(-0.2, 0.2);
  for (int t = 0; t <= DrivingTask::H; ++t) {
    double* row = pr.ref.data() + t * DrivingTask::NX;
    row[0] = v_ref * t * p.dt * std::cos(h_ref);
    row[1] = v_ref * t * p.dt * std::sin(h_ref);
    row[2] = km::wrap_angle(h_ref);
    row[3] = v_ref;
    row[4] = 0;
  }
  for (int t = 0; t < DrivingTask::H; ++t)
    for (int j = 0; j < DrivingTask::NU; ++j) pr.u[t * DrivingTask::NU + j] = rng.next(-u_scale[j], u_scale[j]);
  return pr;
}

Problem<ToyTask> toy_problem(uint32_t id, double u_scale) {
  Problem<ToyTask> pr;
  Uniforms rng{id};
  pr.x0 = {rng.next(-2, 2)};
  for (double& v : pr.ref) v = 0;
  for (double& v : pr.u) v = rng.next(-u_scale, u_scale);
  return pr;
}

template <class Task, class S>
struct Result {
  std::vector<S> u, x;
  S cost{};
  int updates = 0;
};

template <class Task, class S = double>
Result<Task, S> solve(const typename Task::Params& p, const MppiOptions& o, const CandidateContext& c,
                      const Problem<Task>& pr) {
  Result<Task, S> r;
  r.u.assign(pr.u.begin(), pr.u.end());
  r.x.assign((Task::H + 1) * Task::NX, S(0));
  const std::vector<S> x0(pr.x0.begin(), pr.x0.end()), ref(pr.ref.begin(), pr.ref.end());
  r.updates = host::mppi_solve<Task, S>(p, o, c, x0.data(), ref.data(), r.u.data(), r.x.data(), &r.cost);
  return r;
}

//! One sample of one update, recomputed from the formulas of reference.md §7.2.
template <class Task>
struct Sample {
  std::vector<double> v, eps;  // clamped action, post-clamp noise (H, NU)
  double J = 0;                // host::rollout's J of v
  double action = 0;           // Σ_t U_tᵀ Σ⁻¹ ε̃_t (without λ)
};

template <class Task>
Sample<Task> sample(const typename Task::Params& p, const MppiOptions& o, const CandidateContext& c, int update,
                    int k, const std::vector<double>& U, const Problem<Task>& pr, std::vector<double>* states = nullptr) {
  constexpr int NU = Task::NU, H = Task::H;
  Sample<Task> s;
  s.v.resize(H * NU);
  s.eps.resize(H * NU);
  double lb[NU], ub[NU];
  Task::template control_bounds<double>(p, lb, ub);
  for (int t = 0; t < H; ++t)
    for (int j = 0; j < NU; ++j) {
      const double sigma = o.noise_sigma.empty() ? std::sqrt(1e-3) : o.noise_sigma[j];
      const int i = t * NU + j;
      s.v[i] = std::min(std::max(U[i] + sigma * z_at<Task>(o, c, update, k, t, j), lb[j]), ub[j]);
      s.eps[i] = s.v[i] - U[i];
      if (sigma > 0) s.action += U[i] * s.eps[i] / (sigma * sigma);
    }
  std::vector<double> ua(H * NU), x((H + 1) * Task::NX);
  s.J = host::rollout<Task, double>(p, pr.x0.data(), pr.ref.data(), s.v.data(), ua.data(), x.data());
  if (states) *states = x;
  return s;
}

//! One full update in the textbook form: S_k = J(v_k) + λ·action_k (J's stage-0 offset is common to
//! all samples, so softmax weights are the same as the reference's), U' = U + Σ w ε̃.
template <class Task>
std::vector<double> reference_update(const typename Task::Params& p, const MppiOptions& o, const CandidateContext& c,
                                     int update, const std::vector<double>& U, const Problem<Task>& pr) {
  std::vector<Sample<Task>> ss;
  for (int k = 0; k < o.samples; ++k) ss.push_back(sample<Task>(p, o, c, update, k, U, pr));
  double beta = INFINITY;
  for (auto& s : ss) beta = std::min(beta, s.J + o.lambda * s.action);
  std::vector<double> w;
  double eta = 0;
  for (auto& s : ss) { w.push_back(std::exp(-(s.J + o.lambda * s.action - beta) / o.lambda)); eta += w.back(); }
  std::vector<double> out = U;
  for (size_t i = 0; i < out.size(); ++i) {
    double d = 0;
    for (size_t k = 0; k < ss.size(); ++k) d += w[k] / eta * ss[k].eps[i];
    out[i] += d;
  }
  return out;
}

template <class Task, class S>
void expect_consistent(const typename Task::Params& p, const Problem<Task>& pr, const Result<Task, S>& r) {
  // x and cost are exactly host::rollout of the returned u from x0.
  std::vector<S> x0(pr.x0.begin(), pr.x0.end()), ref(pr.ref.begin(), pr.ref.end()), ua(r.u.size()),
      x(r.x.size());
  const S J = host::rollout<Task, S>(p, x0.data(), ref.data(), r.u.data(), ua.data(), x.data());
  EXPECT_EQ(0, std::memcmp(x.data(), r.x.data(), x.size() * sizeof(S)));
  EXPECT_EQ(J, r.cost);
}

//! Every control within [lb, ub] up to rounding: U' = U + Σ w (v − U) is a convex combination of
//! clamped samples, exact in real arithmetic, off by a few ulps of the bound at most in floating point.
template <class Task, class S>
::testing::AssertionResult within_bounds(const typename Task::Params& p, const std::vector<S>& u) {
  S lb[Task::NU], ub[Task::NU];
  Task::template control_bounds<S>(p, lb, ub);
  for (size_t i = 0; i < u.size(); ++i) {
    const int j = static_cast<int>(i % Task::NU);
    const double slack = 4 * std::numeric_limits<S>::epsilon() * std::max(std::fabs(double(lb[j])), std::fabs(double(ub[j])));
    if (!(double(u[i]) >= double(lb[j]) - slack && double(u[i]) <= double(ub[j]) + slack))
      return ::testing::AssertionFailure() << "u[" << i << "] = " << u[i] << " outside [" << lb[j] << ", " << ub[j] << "]";
  }
  return ::testing::AssertionSuccess();
}

// ---- 1. λ → 0: the best sample wins outright ----------------------------------------------------

TEST(Mppi, TinyLambdaReturnsBestSample) {
  const ReacherTask::Params p;
  MppiOptions o;
  o.samples = 20;
  o.lambda = 1e-12;
  o.seed = 11;
  std::set<int> winners;
  for (uint32_t id = 0; id < 40; ++id) {
    const auto pr = reacher_problem(p, id, 0.5);
    const CandidateContext c{id, 0, {}};
    // The reference's S_k: Σ_{t=1}^{H} c(s_t) over the sample's rollout plus λ Σ U Σ⁻¹ ε̃.
    int best = -1;
    double best_S = INFINITY;
    std::vector<Sample<ReacherTask>> ss;
    for (int k = 0; k < o.samples; ++k) {
      std::vector<double> xs;
      ss.push_back(sample<ReacherTask>(p, o, c, 0, k, pr.u, pr, &xs));
      double S = 0;
      for (int t = 1; t <= ReacherTask::H; ++t) S += std::hypot(xs[t * 6 + 2], xs[t * 6 + 3]);
      S += o.lambda * ss.back().action;
      if (S < best_S) { best_S = S; best = k; }
    }
    winners.insert(best);
    std::vector<double> expected(pr.u.size());
    for (size_t i = 0; i < expected.size(); ++i) expected[i] = pr.u[i] + ss[best].eps[i];
    const auto r = solve<ReacherTask>(p, o, c, pr);
    EXPECT_EQ(0, std::memcmp(expected.data(), r.u.data(), expected.size() * sizeof(double))) << "problem " << id;
    EXPECT_ALLCLOSE(r.u, ss[best].v, (Tol{1e-15, 0}));  // U + (v − U) == v up to one rounding
    expect_consistent(p, pr, r);
  }
  EXPECT_GT(winners.size(), 5u) << "the winner should vary with the problem, not sit at one index";
}

// ---- 2. λ → ∞: uniform weights --------------------------------------------------------------------

TEST(Mppi, HugeLambdaAveragesTheNoise) {
  const ReacherTask::Params p;
  MppiOptions o;
  o.samples = 7;
  o.lambda = 1e12;
  o.seed = 5;
  for (uint32_t id = 0; id < 20; ++id) {
    auto pr = reacher_problem(p, id, 0.0);  // U = 0: no action cost, so S_k/λ → 0 and w_k → 1/K
    const CandidateContext c{id, 3, {}};
    std::vector<double> expected(pr.u.size(), 0.0);
    for (int k = 0; k < o.samples; ++k) {
      const auto s = sample<ReacherTask>(p, o, c, 0, k, pr.u, pr);
      for (size_t i = 0; i < expected.size(); ++i) expected[i] += s.eps[i] / o.samples;
    }
    const auto r = solve<ReacherTask>(p, o, c, pr);
    // |S_k − β|/λ ≲ 1e-11, so each weight is 1/K to ~1e-11 relative; |ε̃| < 0.2.
    EXPECT_ALLCLOSE(r.u, expected, (Tol{1e-12, 0}));
    // And the noise really moved U (the test would pass vacuously with a zero update).
    EXPECT_GT(std::fabs(r.u[0]) + std::fabs(r.u[1]), 1e-4);
  }
}

TEST(Mppi, HugeLambdaWithNominalWeighsByActionCostOnly) {
  // With U ≠ 0 the action term λ U Σ⁻¹ ε̃ grows with λ, so as λ → ∞ the weights tend to
  // softmax(−Σ_t U_tᵀ Σ⁻¹ ε̃_t): pins the sign of the action cost and the use of Σ⁻¹ = 1/σ².
  const ReacherTask::Params p;
  MppiOptions o;
  o.samples = 5;
  o.lambda = 1e9;
  o.noise_sigma = {0.8, 0.4};
  o.seed = 9;
  for (uint32_t id = 0; id < 20; ++id) {
    auto pr = reacher_problem(p, id, 0.0);
    for (int t = 0; t < ReacherTask::H; ++t) { pr.u[2 * t] = 0.05 * (t % 3 - 1); pr.u[2 * t + 1] = 0.03; }
    const CandidateContext c{id, 0, {}};
    std::vector<Sample<ReacherTask>> ss;
    double amin = INFINITY;
    for (int k = 0; k < o.samples; ++k) {
      ss.push_back(sample<ReacherTask>(p, o, c, 0, k, pr.u, pr));
      amin = std::min(amin, ss.back().action);
    }
    std::vector<double> w;
    double eta = 0, wmax = 0;
    for (auto& s : ss) { w.push_back(std::exp(-(s.action - amin))); eta += w.back(); }
    std::vector<double> expected = pr.u;
    for (size_t i = 0; i < expected.size(); ++i)
      for (int k = 0; k < o.samples; ++k) expected[i] += w[k] / eta * ss[k].eps[i];
    for (double wk : w) wmax = std::max(wmax, wk / eta);
    EXPECT_LT(wmax, 0.95) << "weights should be spread, or the check reduces to test 1";
    const auto r = solve<ReacherTask>(p, o, c, pr);
    // Neglected rollout term: |ΔJ|/λ ≲ 1e-9 relative change of the weights, times |ε̃| ≤ 2.
    EXPECT_ALLCLOSE(r.u, expected, (Tol{1e-8, 0}));
  }
}

// ---- 3. a hand-computed two-sample update on the toy task ---------------------------------------

TEST(Mppi, ToyTwoSamplesMatchHandComputedWeights) {
  const ToyTask::Params p;
  MppiOptions o;
  o.samples = 2;
  const double lambda = 1.0, sigma = 0.4;  // chosen (with the seed) so that both weights are far from 0 and 1
  o.lambda = lambda;
  o.noise_sigma = {sigma};
  o.seed = 4;
  const CandidateContext c{3, 1, {}};
  const double U[5] = {0.3, -0.2, 0.95, 0.1, -0.6};
  const auto potential = [](double x) { return (x * x + 0.05) * (x + 1.5) * (x + 1.5) * (x - 2) * (x - 2); };
  double S[2], eps[2][5];
  bool clamped = false;
  for (int k = 0; k < 2; ++k) {
    double x = 0, rollout = 0, action = 0;
    for (int t = 0; t < 5; ++t) {
      const double raw = U[t] + sigma * philox_normal(4, 3, 1, 0, static_cast<uint32_t>(k * 5 + t));
      const double v = std::min(std::max(raw, -1.0), 1.0);
      clamped = clamped || v != raw;
      eps[k][t] = v - U[t];
      x += v;                                  // x_{t+1} = x_t + v_t
      rollout += potential(x);                 // Σ_{t=1}^{5} c(x_t); c(x_0) is common to both
      action += U[t] * eps[k][t] / (sigma * sigma);   // U_tᵀ Σ⁻¹ ε̃_t
    }
    S[k] = rollout + lambda * action;
  }
  ASSERT_TRUE(clamped) << "the seed should make a sample hit the bound, so post-clamp noise is checked";
  const double w0 = 1.0 / (1.0 + std::exp(-(S[1] - S[0]) / lambda)), w1 = 1.0 - w0;
  ASSERT_GT(std::min(w0, w1), 0.02) << "pick a seed with a non-degenerate pair of weights";
  Problem<ToyTask> pr;
  pr.x0 = {0};
  for (double& r : pr.ref) r = 0;
  std::vector<double> expected(5);
  for (int t = 0; t < 5; ++t) { pr.u[t] = U[t]; expected[t] = U[t] + w0 * eps[0][t] + w1 * eps[1][t]; }
  const auto r = solve<ToyTask>(p, o, c, pr);
  EXPECT_ALLCLOSE(r.u, expected, (Tol{1e-14, 1e-14}));
  double J = 0, x = 0;
  for (int t = 0; t < 5; ++t) { J += potential(x); x += std::min(std::max(r.u[t], -1.0), 1.0); }
  J += potential(x);
  EXPECT_NEAR(r.cost, J, 1e-12 * J);
  EXPECT_EQ(r.updates, 1);
}

TEST(Mppi, ZeroSigmaMeansNoNoiseOnThatControl) {
  const ToyTask::Params p;
  MppiOptions o;
  o.samples = 3;
  o.noise_sigma = {0.0};
  Problem<ToyTask> pr = toy_problem(1, 0.9);
  auto r = solve<ToyTask>(p, o, CandidateContext{}, pr);
  EXPECT_EQ(r.u, pr.u);  // in bounds: ε̃ = 0 exactly, and no 0·∞ in the action cost
  pr.u = {1.7, -0.3, -2.5, 0.2, 0.0};
  r = solve<ToyTask>(p, o, CandidateContext{}, pr);
  EXPECT_ALLCLOSE(r.u, (std::vector<double>{1.0, -0.3, -1.0, 0.2, 0.0}), (Tol{1e-15, 0}));  // only the clamp acts

  // Driving with noise on acceleration only: the steering-rate sequence must stay as it was.
  const DrivingTask::Params pd;
  MppiOptions od;
  od.samples = 8;
  od.noise_sigma = {0.5, 0.0};
  const double scale[2] = {2.0, 0.4};
  const auto prd = driving_problem(pd, 4, scale);
  const auto rd = solve<DrivingTask>(pd, od, CandidateContext{4, 0, {}}, prd);
  bool accel_moved = false;
  for (int t = 0; t < DrivingTask::H; ++t) {
    EXPECT_EQ(rd.u[2 * t + 1], prd.u[2 * t + 1]);
    accel_moved = accel_moved || rd.u[2 * t] != prd.u[2 * t];
  }
  EXPECT_TRUE(accel_moved);
}

// ---- 4. the paper's task at the paper's budgets ----------------------------------------------------

template <class S>
void reacher_online_vs_oracle(int problems, double min_se_margin) {
  const ReacherTask::Params p;
  MppiOptions online, oracle;
  online.samples = 3;   // spec/port.md "Budgets": one update, 3 / 50 samples, λ = 1e-4, Σ = 1e-3·I
  oracle.samples = 50;
  double sum_diff = 0, sum_diff2 = 0, sum3 = 0, sum50 = 0;
  for (int id = 0; id < problems; ++id) {
    const auto pr = reacher_problem(p, static_cast<uint32_t>(id), 1.0);
    const CandidateContext c{static_cast<uint32_t>(id), 0, {}};
    const auto r3 = solve<ReacherTask, S>(p, online, c, pr);
    const auto r50 = solve<ReacherTask, S>(p, oracle, c, pr);
    for (const auto* r : {&r3, &r50}) {
      ASSERT_TRUE(host::all_finite(r->u.data(), static_cast<int>(r->u.size()))) << "problem " << id;
      ASSERT_TRUE(host::all_finite(r->x.data(), static_cast<int>(r->x.size()))) << "problem " << id;
      ASSERT_TRUE(km::isfinite(r->cost)) << "problem " << id;
      ASSERT_TRUE(within_bounds<ReacherTask>(p, r->u)) << "problem " << id;
      expect_consistent(p, pr, *r);
    }
    const double d = double(r3.cost) - double(r50.cost);
    sum_diff += d; sum_diff2 += d * d; sum3 += double(r3.cost); sum50 += double(r50.cost);
  }
  const double n = problems, mean = sum_diff / n, se = std::sqrt((sum_diff2 / n - mean * mean) / (n - 1));
  EXPECT_LT(sum50 / n, sum3 / n);
  // The seeds are fixed, so this is deterministic; the margin in standard errors says the gap is not
  // a near-tie that a harmless change of rounding could flip.
  EXPECT_GT(mean, min_se_margin * se) << "mean J3 − J50 = " << mean << ", s.e. " << se;
  std::printf("reacher %s, %d problems: mean J online (3) %.6f, oracle (50) %.6f, diff %.3g +- %.2g\n",
              sizeof(S) == 4 ? "float" : "double", problems, sum3 / n, sum50 / n, mean, se);
}

TEST(Mppi, ReacherOracleBeatsOnlineOnAverage) { reacher_online_vs_oracle<double>(1000, 5.0); }
TEST(Mppi, ReacherOracleBeatsOnlineOnAverageFloat) { reacher_online_vs_oracle<float>(1000, 5.0); }

// ---- 5. the other tasks: finite, in bounds, consistent; and several updates --------------------------

template <class Task, class MakeProblem>
void other_task(const typename Task::Params& p, MppiOptions o, MakeProblem make, int problems) {
  double J_nominal = 0, J_mppi = 0;
  for (int id = 0; id < problems; ++id) {
    const Problem<Task> pr = make(static_cast<uint32_t>(id));
    const CandidateContext c{static_cast<uint32_t>(id), 2, {}};
    const auto r = solve<Task>(p, o, c, pr);
    ASSERT_EQ(r.updates, o.updates);
    ASSERT_TRUE(host::all_finite(r.u.data(), static_cast<int>(r.u.size()))) << Task::kName << " problem " << id;
    ASSERT_TRUE(host::all_finite(r.x.data(), static_cast<int>(r.x.size()))) << Task::kName << " problem " << id;
    ASSERT_TRUE(std::isfinite(r.cost));
    ASSERT_TRUE(within_bounds<Task>(p, r.u)) << Task::kName << " problem " << id;
    expect_consistent(p, pr, r);
    const auto rf = solve<Task, float>(p, o, c, pr);
    ASSERT_TRUE(host::all_finite(rf.u.data(), static_cast<int>(rf.u.size())));
    ASSERT_TRUE(std::isfinite(rf.cost));
    ASSERT_TRUE(within_bounds<Task>(p, rf.u)) << Task::kName << " float, problem " << id;
    std::vector<double> ua(pr.u.size()), x(r.x.size());
    J_nominal += host::rollout<Task, double>(p, pr.x0.data(), pr.ref.data(), pr.u.data(), ua.data(), x.data());
    J_mppi += r.cost;
  }
  // Sanity of the direction of the update (a sign error in the weights would favour bad samples).
  EXPECT_LT(J_mppi, J_nominal) << Task::kName;
}

TEST(Mppi, CartpoleFiniteAndInBounds) {
  const CartpoleTask::Params p;
  MppiOptions o;
  o.samples = 16; o.updates = 3; o.noise_sigma = {2.0}; o.lambda = 1e-2;
  other_task<CartpoleTask>(p, o, [](uint32_t id) { return cartpole_problem(id, 8.0); }, 200);
}

TEST(Mppi, DrivingFiniteAndInBounds) {
  const DrivingTask::Params p;
  MppiOptions o;
  o.samples = 16; o.updates = 3; o.noise_sigma = {1.0, 0.2}; o.lambda = 1e-1;
  const double scale[2] = {4.5, 0.75};  // 1.5 × the bounds: the nominal itself is often clamped
  other_task<DrivingTask>(p, o, [&](uint32_t id) { return driving_problem(p, id, scale); }, 200);
}

TEST(Mppi, ToyFiniteAndInBounds) {
  const ToyTask::Params p;
  MppiOptions o;
  o.samples = 16; o.updates = 3; o.noise_sigma = {0.5}; o.lambda = 1e-3;
  other_task<ToyTask>(p, o, [](uint32_t id) { return toy_problem(id, 1.5); }, 200);
}

TEST(Mppi, SeveralUpdatesRepeatWithoutShift) {
  // updates = 3 is three reference updates from the running U, with noise streams c = 0, 1, 2.
  // The reference form sums J (with its stage-0 term), mppi.hpp sums J − ℓ_0(x_0, 0): equal weights
  // in exact arithmetic, which this also checks on a task with control costs.
  const CartpoleTask::Params p;
  MppiOptions o;
  o.samples = 6; o.updates = 3; o.noise_sigma = {1.5}; o.lambda = 0.05; o.seed = 21;
  for (uint32_t id = 0; id < 30; ++id) {
    const auto pr = cartpole_problem(id, 4.0);
    const CandidateContext c{id, 1, {}};
    std::vector<double> U = pr.u;
    for (int it = 0; it < o.updates; ++it) U = reference_update<CartpoleTask>(p, o, c, it, U, pr);
    const auto r = solve<CartpoleTask>(p, o, c, pr);
    EXPECT_EQ(r.updates, 3);
    EXPECT_ALLCLOSE(r.u, U, (Tol{1e-10, 1e-10}));
  }
}

TEST(Mppi, DeadlineStopsAfterOneUpdate) {
  const ToyTask::Params p;
  MppiOptions o;
  o.samples = 4; o.updates = 5; o.noise_sigma = {0.3};
  const auto pr = toy_problem(2, 0.5);
  CandidateContext c{2, 0, host::Deadline::after_ms(0.001)};
  std::this_thread::sleep_for(std::chrono::milliseconds(2));  // the deadline has passed before the call
  const auto late = solve<ToyTask>(p, o, c, pr);
  EXPECT_EQ(late.updates, 1);
  MppiOptions one = o;
  one.updates = 1;
  const auto single = solve<ToyTask>(p, one, CandidateContext{2, 0, {}}, pr);
  EXPECT_EQ(late.u, single.u);
  const auto full = solve<ToyTask>(p, o, CandidateContext{2, 0, {}}, pr);
  EXPECT_EQ(full.updates, 5);
}

TEST(Mppi, RejectsInvalidOptions) {
  const ToyTask::Params p;
  const auto pr = toy_problem(0, 0.5);
  MppiOptions bad;
  bad.noise_sigma = {0.1, 0.1};
  EXPECT_THROW(solve<ToyTask>(p, bad, CandidateContext{}, pr), Error);
  bad = MppiOptions{};
  bad.lambda = 0;
  EXPECT_THROW(solve<ToyTask>(p, bad, CandidateContext{}, pr), Error);
  bad = MppiOptions{};
  bad.samples = 0;
  EXPECT_THROW(solve<ToyTask>(p, bad, CandidateContext{}, pr), Error);
}

// ---- 6. determinism and stream independence ------------------------------------------------------

TEST(Mppi, SameSeedSameBitsOtherStreamsDiffer) {
  const ReacherTask::Params p;
  MppiOptions o;
  o.samples = 10;
  const auto pr = reacher_problem(p, 77, 0.5);
  const auto a = solve<ReacherTask>(p, o, CandidateContext{5, 2, {}}, pr);
  const auto b = solve<ReacherTask>(p, o, CandidateContext{5, 2, {}}, pr);
  EXPECT_EQ(0, std::memcmp(a.u.data(), b.u.data(), a.u.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(a.x.data(), b.x.data(), a.x.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(&a.cost, &b.cost, sizeof(double)));
  MppiOptions o2 = o;
  o2.seed = 1;
  EXPECT_NE(solve<ReacherTask>(p, o2, CandidateContext{5, 2, {}}, pr).u, a.u) << "seed";
  o2.seed = o.seed + (uint64_t{1} << 32);  // the seed's high word is part of the key too
  EXPECT_NE(solve<ReacherTask>(p, o2, CandidateContext{5, 2, {}}, pr).u, a.u) << "seed high word";
  EXPECT_NE(solve<ReacherTask>(p, o, CandidateContext{6, 2, {}}, pr).u, a.u) << "problem id";
  EXPECT_NE(solve<ReacherTask>(p, o, CandidateContext{5, 3, {}}, pr).u, a.u) << "candidate";
  EXPECT_NE(solve<ReacherTask>(p, o, CandidateContext{2, 5, {}}, pr).u, a.u) << "swapped ids";
}

TEST(Mppi, BatchEqualsEachAloneBitForBit) {
  // Candidates solved in any order, on any thread, give the bits they give alone.
  const ReacherTask::Params p;
  MppiOptions o;
  o.samples = 12; o.updates = 2;
  const int B = 16, K = 8;
  std::vector<Problem<ReacherTask>> probs;
  for (int b = 0; b < B; ++b) probs.push_back(reacher_problem(p, 100 + b, 0.7));
  std::vector<Result<ReacherTask, double>> alone(B * K), batch(B * K);
  for (int i = 0; i < B * K; ++i)
    alone[i] = solve<ReacherTask>(p, o, CandidateContext{uint32_t(100 + i / K), uint32_t(i % K), {}}, probs[i / K]);
#pragma omp parallel for schedule(dynamic, 1)
  for (int r = 0; r < B * K; ++r) {
    const int i = B * K - 1 - r;
    batch[i] = solve<ReacherTask>(p, o, CandidateContext{uint32_t(100 + i / K), uint32_t(i % K), {}}, probs[i / K]);
  }
  for (int i = 0; i < B * K; ++i) {
    EXPECT_EQ(0, std::memcmp(alone[i].u.data(), batch[i].u.data(), alone[i].u.size() * sizeof(double))) << i;
    EXPECT_EQ(0, std::memcmp(&alone[i].cost, &batch[i].cost, sizeof(double))) << i;
  }
  // The K candidates of one problem start from the same nominal here, yet must draw different noise.
  EXPECT_NE(alone[0].u, alone[1].u);
}

TEST(Mppi, NoiseStreamsNestAcrossSampleCounts) {
  // The first K samples of a larger run are the K samples of a smaller run (n depends on k, not on
  // the sample count): with λ → 0 the 50-sample answer is never worse in S than the 3-sample one.
  const ReacherTask::Params p;
  MppiOptions o3, o50;
  o3.samples = 3; o50.samples = 50;
  o3.lambda = o50.lambda = 1e-12;
  for (uint32_t id = 0; id < 50; ++id) {
    const auto pr = reacher_problem(p, id, 0.5);
    const CandidateContext c{id, 0, {}};
    const auto r3 = solve<ReacherTask>(p, o3, c, pr), r50 = solve<ReacherTask>(p, o50, c, pr);
    // Rollout cost of the winner (J − c(s_0)) plus its action cost, for both.
    const auto score = [&](const std::vector<double>& u) {
      std::vector<double> ua(u.size()), x(11 * 6), eps(u.size());
      const double J = host::rollout<ReacherTask, double>(p, pr.x0.data(), pr.ref.data(), u.data(), ua.data(), x.data());
      double a = 0;
      for (size_t i = 0; i < u.size(); ++i) a += pr.u[i] * (u[i] - pr.u[i]) / 1e-3;
      return J + 1e-12 * a;
    };
    EXPECT_LE(score(r50.u), score(r3.u) + 1e-12) << "problem " << id;
  }
}

// ---- 7. the sample loop on several threads ---------------------------------------------------------

//! A spy on which threads run the samples: the distinct threads that called step() since the last
//! reset (a generation count, so thread_local marks from earlier runs do not count).
std::atomic<int> g_spy_generation{0}, g_spy_threads{0};
std::atomic<bool> g_spy_wait_for_second{false};
thread_local int t_spy_generation = -1;

//! Cart-pole's dynamics and cost over 100 steps (MPPI at the horizons sampling-MPC users run), its
//! step() counting the threads it runs on. With g_spy_wait_for_second, the first step waits (up to
//! 2 s) until a second thread has run a step, so that whether the loop was shared does not depend
//! on how fast the OS wakes the second thread.
struct SpyCartpoleH100 : CartpoleTask {
  static constexpr int H = 100;
  template <class S>
  static void step(const Params& p, const S* x, const S* u, S* xn, S* ua) {
    if (t_spy_generation != g_spy_generation.load()) {
      t_spy_generation = g_spy_generation.load();
      g_spy_threads.fetch_add(1);
    }
    if (g_spy_wait_for_second.load()) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
      while (g_spy_threads.load() < 2 && std::chrono::steady_clock::now() < until) std::this_thread::yield();
      g_spy_wait_for_second = false;
    }
    CartpoleTask::step<S>(p, x, u, xn, ua);
  }
};

void spy_reset(bool wait_for_second) {
  g_spy_generation.fetch_add(1);
  g_spy_threads = 0;
  g_spy_wait_for_second = wait_for_second;
}

Problem<SpyCartpoleH100> long_cartpole_problem() {
  using Task = SpyCartpoleH100;
  Problem<Task> pr;
  Uniforms rng{4242};
  pr.x0 = {rng.next(-1, 1), rng.next(-1, 1), rng.next(-kPi, kPi), rng.next(-1, 1)};
  for (int t = 0; t <= Task::H; ++t) {
    double* row = pr.ref.data() + t * Task::NX;
    row[0] = 1.5; row[1] = row[2] = row[3] = 0;
  }
  for (double& v : pr.u) v = rng.next(-2, 2);
  return pr;
}

//! 4 096 samples x H 100 (far above kMppiParallelMinSampleSteps), wide noise clamped often at ±5.5,
//! λ = 1 so that many samples carry weight.
MppiOptions long_cartpole_options() {
  MppiOptions o;
  o.samples = 4096;
  o.updates = 2;
  o.noise_sigma = {2.0};
  o.lambda = 1.0;
  o.seed = 99;
  return o;
}

//! The same update on 1, 2 and 3 threads: u, x and J bit for bit the same (each sample writes only
//! its own S_k and noise row; β, η and the update stay serial), the loop really shared with a second
//! thread (the spy), and u moved by the update (so equal bits mean something). The pool's load
//! sensing is off here (miso/parallel.hpp: else on a loaded machine, e.g. under ctest -j2, it
//! rightly declines to share), and it may still decline a loop (a worker it has just started, or a
//! pause after sharing lost, at most 128 ms), so a run that was not shared is repeated, 0.2 s
//! later, up to 5 times; a loop that never shares fails. Every run's bits are compared.
template <class S>
void expect_threads_bit_identical() {
  using Task = SpyCartpoleH100;
  const Task::Params p;
  const auto pr = long_cartpole_problem();
  const MppiOptions o = long_cartpole_options();
  ASSERT_TRUE(host::mppi_shares_samples(o.samples, Task::H));
  const CandidateContext c{7, 3, {}};
  const int saved = omp_get_max_threads();
  const bool saved_aware = load_aware();
  set_load_aware(false);
  omp_set_num_threads(3);  // start the pool's workers before the runs that count
  parallel_chunks(4, [](int64_t) {});
  std::vector<Result<Task, S>> r;
  for (int threads : {1, 2, 3}) {
    omp_set_num_threads(threads);  // the pool's thread count (miso::parallel_threads)
    for (int attempt = 0; attempt < (threads > 1 ? 5 : 1); ++attempt) {
      if (attempt > 0) std::this_thread::sleep_for(std::chrono::milliseconds(200));
      spy_reset(threads > 1);
      r.push_back(solve<Task, S>(p, o, c, pr));
      if (g_spy_threads.load() >= 2) break;
    }
    if (threads == 1) EXPECT_EQ(g_spy_threads.load(), 1) << "one thread configured, yet the samples ran on several";
    else EXPECT_GE(g_spy_threads.load(), 2) << "the sample loop was never shared with a second thread (" << threads << " configured)";
  }
  omp_set_num_threads(saved);
  set_load_aware(saved_aware);
  spy_reset(false);
  std::vector<S> u0(pr.u.begin(), pr.u.end());
  EXPECT_NE(0, std::memcmp(r[0].u.data(), u0.data(), u0.size() * sizeof(S))) << "the update left u unchanged";
  EXPECT_EQ(r[0].updates, 2);
  for (size_t i = 1; i < r.size(); ++i) {
    SCOPED_TRACE("run " + std::to_string(i) + " vs the one-thread run");
    EXPECT_EQ(0, std::memcmp(r[i].u.data(), r[0].u.data(), r[0].u.size() * sizeof(S))) << "u";
    EXPECT_EQ(0, std::memcmp(r[i].x.data(), r[0].x.data(), r[0].x.size() * sizeof(S))) << "x";
    EXPECT_EQ(0, std::memcmp(&r[i].cost, &r[0].cost, sizeof(S))) << "cost";
    EXPECT_EQ(r[i].updates, r[0].updates);
  }
}
TEST(Mppi, SampleLoopOnSeveralThreadsGivesTheOneThreadBitsDouble) { expect_threads_bit_identical<double>(); }
TEST(Mppi, SampleLoopOnSeveralThreadsGivesTheOneThreadBitsFloat) { expect_threads_bit_identical<float>(); }

// Nested in a parallel loop (the batch driver's over candidates) the samples stay on the thread
// that runs the candidate, and an update below the threshold never shares.
TEST(Mppi, SampleLoopStaysOnItsThreadWhenNestedOrSmall) {
  using Task = SpyCartpoleH100;
  const Task::Params p;
  const auto pr = long_cartpole_problem();
  const CandidateContext c{7, 3, {}};
  const int saved = omp_get_max_threads();
  omp_set_num_threads(2);
  spy_reset(false);
  Result<Task, double> nested;
#pragma omp parallel num_threads(2)
  if (omp_get_thread_num() == 0) nested = solve<Task, double>(p, long_cartpole_options(), c, pr);
  EXPECT_EQ(g_spy_threads.load(), 1) << "inside an OpenMP region the samples were shared";
  spy_reset(false);
  MppiOptions small = long_cartpole_options();
  small.samples = static_cast<int>(host::kMppiParallelMinSampleSteps / Task::H) - 1;
  ASSERT_GE(small.samples, 1);
  ASSERT_FALSE(host::mppi_shares_samples(small.samples, Task::H));
  solve<Task, double>(p, small, c, pr);
  EXPECT_EQ(g_spy_threads.load(), 1) << "an update below the threshold was shared";
  omp_set_num_threads(saved);
}

}  // namespace
}  // namespace miso
