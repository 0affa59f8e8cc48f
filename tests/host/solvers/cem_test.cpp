// Tests of miso/solvers/cem.hpp: with one iteration and no momentum the result is the brute-force
// best of the exact samples (recomputed here straight from philox_normal with the index map
// documented in kernels/solvers/noise.hpp, so a change of map fails), several iterations against
// a textbook refit written out again, NaN never passes, determinism by seed and stream
// independence (from MPPI's streams too), bounds and the never-worse-than-the-start rule on every
// task, option validation naming the field, and the optimizer table.
#include "miso/solvers/cem.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <thread>
#include <vector>

#include "common/allclose.hpp"
#include "common/lq_task.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/solvers/solve_task.hpp"
#include "miso/tasks.hpp"

namespace miso {
namespace {

using host::CandidateContext;
using test::Tol;

// ---- independent helpers (nothing from cem.hpp) ---------------------------------------------------

//! The documented map: philox_normal(seed, problem, candidate, 2^31 | iteration, (k·H + t)·NU + j).
template <class Task>
double z_at(const CemOptions& o, const CandidateContext& c, int it, int k, int t, int j) {
  return philox_normal(o.seed, c.problem_id, c.candidate, 0x80000000u | static_cast<uint32_t>(it),
                       static_cast<uint32_t>((k * Task::H + t) * Task::NU + j));
}

template <class Task>
double J_of(const typename Task::Params& p, const std::vector<double>& x0, const std::vector<double>& ref,
            const std::vector<double>& u) {
  std::vector<double> ua(u.size()), x((Task::H + 1) * Task::NX);
  const double J = host::rollout<Task, double>(p, x0.data(), ref.data(), u.data(), ua.data(), x.data());
  return std::isfinite(J) ? J : INFINITY;
}

//! One textbook CEM: samples, elites by sorted cost, population mean/std, momentum; returns the final
//! mean and, through best, the lowest-J sequence among the start, all samples and the final mean.
template <class Task>
std::vector<double> textbook_cem(const typename Task::Params& p, const CemOptions& o, const CandidateContext& c,
                                 const std::vector<double>& x0, const std::vector<double>& ref,
                                 const std::vector<double>& u0, std::vector<double>* best, double* best_J) {
  constexpr int NU = Task::NU, H = Task::H;
  double lb[NU], ub[NU];
  Task::template control_bounds<double>(p, lb, ub);
  const double sigma0 = o.init_std.empty() ? std::sqrt(1e-3) : -1;
  std::vector<double> mean = u0, sd(u0.size());
  for (size_t i = 0; i < sd.size(); ++i) sd[i] = sigma0 > 0 ? sigma0 : o.init_std[i % NU];
  *best = u0;
  *best_J = J_of<Task>(p, x0, ref, u0);
  const int n_elite = std::max(1, static_cast<int>(std::ceil(o.elite_fraction * o.samples - 1e-9)));
  for (int it = 0; it < o.iterations; ++it) {
    std::vector<std::vector<double>> v(o.samples, std::vector<double>(u0.size()));
    std::vector<double> J(o.samples);
    for (int k = 0; k < o.samples; ++k) {
      for (int t = 0; t < H; ++t)
        for (int j = 0; j < NU; ++j) {
          const int i = t * NU + j;
          v[k][i] = std::min(std::max(mean[i] + sd[i] * z_at<Task>(o, c, it, k, t, j), lb[j]), ub[j]);
        }
      J[k] = J_of<Task>(p, x0, ref, v[k]);
      if (J[k] < *best_J) { *best_J = J[k]; *best = v[k]; }
    }
    std::vector<int> idx(o.samples);
    std::iota(idx.begin(), idx.end(), 0);
    std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return J[a] < J[b]; });
    std::vector<int> el;
    for (int e = 0; e < n_elite && std::isfinite(J[idx[e]]); ++e) el.push_back(idx[e]);
    std::sort(el.begin(), el.end());
    if (el.empty()) continue;
    for (size_t i = 0; i < mean.size(); ++i) {
      double m = 0, var = 0;
      for (int k : el) m += v[k][i];
      m /= el.size();
      for (int k : el) var += (v[k][i] - m) * (v[k][i] - m);
      mean[i] = o.momentum * mean[i] + (1 - o.momentum) * m;
      sd[i] = o.momentum * sd[i] + (1 - o.momentum) * std::sqrt(var / el.size());
    }
  }
  if (J_of<Task>(p, x0, ref, mean) < *best_J) { *best = mean; *best_J = J_of<Task>(p, x0, ref, mean); }
  return mean;
}

template <class Task, class S = double>
struct Run {
  std::vector<S> u, x;
  S cost{};
  int iterations = 0;
};

template <class Task, class S = double>
Run<Task, S> run(const typename Task::Params& p, const CemOptions& o, const CandidateContext& c, const std::vector<double>& x0,
                 const std::vector<double>& ref, const std::vector<double>& u0) {
  Run<Task, S> r;
  r.u.assign(u0.begin(), u0.end());
  r.x.resize((Task::H + 1) * Task::NX);
  const std::vector<S> xs(x0.begin(), x0.end()), rs(ref.begin(), ref.end());
  r.iterations = host::cem_solve<Task, S>(p, o, c, xs.data(), rs.data(), r.u.data(), r.x.data(), &r.cost);
  return r;
}

//! Problem b of a sampled batch in double (x0, reference) and a random start inside the box.
template <class Task>
void problem(uint32_t b, std::vector<double>* x0, std::vector<double>* ref, std::vector<double>* u0, double spread = 1.0) {
  const auto pb = sample_problems<double>(Task::kName, 1, 1000 + b);
  *x0 = pb.x0;
  *ref = pb.reference;
  double lb[Task::NU], ub[Task::NU];
  Task::template control_bounds<double>(typename Task::Params{}, lb, ub);
  u0->resize(Task::H * Task::NU);
  for (int i = 0; i < Task::H * Task::NU; ++i) {
    const int j = i % Task::NU;
    const double w = 0.5 + 0.5 * std::sin(12.9898 * (i + 1) + 78.233 * (b + 1));  // in [0, 1]
    (*u0)[i] = 0.5 * (lb[j] + ub[j]) + spread * (w - 0.5) * (ub[j] - lb[j]);
  }
}

// ---- 1. brute force: one iteration, no momentum ----------------------------------------------------

template <class Task>
void brute_force(double init_std) {
  const typename Task::Params p;
  CemOptions o;
  o.iterations = 1;
  o.samples = 24;
  o.momentum = 0;
  o.elite_fraction = 0.25;
  o.init_std.assign(Task::NU, init_std);
  o.seed = 17;
  int sample_wins = 0;
  for (uint32_t b = 0; b < 30; ++b) {
    std::vector<double> x0, ref, u0;
    problem<Task>(b, &x0, &ref, &u0);
    const CandidateContext c{b, 3, {}};
    // The exact samples, their J, and the contenders: the start, every sample, the elite mean.
    double lb[Task::NU], ub[Task::NU];
    Task::template control_bounds<double>(p, lb, ub);
    std::vector<std::vector<double>> v(o.samples, std::vector<double>(u0.size()));
    std::vector<double> J(o.samples);
    for (int k = 0; k < o.samples; ++k) {
      for (int t = 0; t < Task::H; ++t)
        for (int j = 0; j < Task::NU; ++j) {
          const int i = t * Task::NU + j;
          v[k][i] = std::min(std::max(u0[i] + init_std * z_at<Task>(o, c, 0, k, t, j), lb[j]), ub[j]);
        }
      J[k] = J_of<Task>(p, x0, ref, v[k]);
    }
    const int k_min = static_cast<int>(std::min_element(J.begin(), J.end()) - J.begin());
    std::vector<int> idx(o.samples);
    std::iota(idx.begin(), idx.end(), 0);
    std::stable_sort(idx.begin(), idx.end(), [&](int a, int b2) { return J[a] < J[b2]; });
    std::vector<double> mean(u0.size(), 0.0);
    for (int e = 0; e < 6; ++e)  // ceil(0.25 · 24) = 6 elites
      for (size_t i = 0; i < mean.size(); ++i) mean[i] += v[idx[e]][i] / 6;
    const double J0 = J_of<Task>(p, x0, ref, u0), Jm = J_of<Task>(p, x0, ref, mean);
    const auto r = run<Task>(p, o, c, x0, ref, u0);
    EXPECT_EQ(r.iterations, 1);
    const double expected = std::min({J0, J[k_min], Jm});
    EXPECT_NEAR(r.cost, expected, 1e-12 * (1 + std::fabs(expected))) << Task::kName << " problem " << b;
    if (J[k_min] < J0 && J[k_min] < Jm) {
      ++sample_wins;
      EXPECT_EQ(0, std::memcmp(r.u.data(), v[k_min].data(), u0.size() * sizeof(double))) << Task::kName << " problem " << b;
    }
  }
  EXPECT_GT(sample_wins, 5) << Task::kName << ": the best sample should win on many problems, or the test is vacuous";
}

TEST(Cem, OneIterationReturnsTheBruteForceBestSampleToy) { brute_force<ToyTask>(0.5); }
TEST(Cem, OneIterationReturnsTheBruteForceBestSampleReacher) { brute_force<ReacherTask>(0.5); }
TEST(Cem, OneIterationReturnsTheBruteForceBestSampleCartpole) { brute_force<CartpoleTask>(3.0); }

// ---- 2. several iterations with momentum against the textbook refit ---------------------------------

template <class Task>
void several_iterations(std::vector<double> init_std) {
  const typename Task::Params p;
  CemOptions o;
  o.iterations = 4;
  o.samples = 10;
  o.elite_fraction = 0.3;
  o.momentum = 0.4;
  o.init_std = init_std;
  o.seed = 5;
  for (uint32_t b = 0; b < 20; ++b) {
    std::vector<double> x0, ref, u0, best;
    problem<Task>(b, &x0, &ref, &u0);
    const CandidateContext c{b, 1, {}};
    double best_J = 0;
    textbook_cem<Task>(p, o, c, x0, ref, u0, &best, &best_J);
    const auto r = run<Task>(p, o, c, x0, ref, u0);
    EXPECT_EQ(r.iterations, 4);
    EXPECT_ALLCLOSE(r.u, best, (Tol{1e-12, 1e-12}));
    EXPECT_NEAR(r.cost, best_J, 1e-10 * (1 + std::fabs(best_J)));
  }
}

TEST(Cem, SeveralIterationsMatchTheTextbookRefitDriving) { several_iterations<DrivingTask>({1.0, 0.2}); }
TEST(Cem, SeveralIterationsMatchTheTextbookRefitCartpole) { several_iterations<CartpoleTask>({2.0}); }

// ---- 3. every task: finite, in bounds, never worse than the start, consistent; float too -----------

template <class Task>
void every_task(std::vector<double> init_std) {
  const typename Task::Params p;
  CemOptions o;
  o.iterations = 3;
  o.samples = 16;
  o.init_std = init_std;
  double lb[Task::NU], ub[Task::NU];
  Task::template control_bounds<double>(p, lb, ub);
  double J_start = 0, J_cem = 0;
  for (uint32_t b = 0; b < 50; ++b) {
    std::vector<double> x0, ref, u0;
    problem<Task>(b, &x0, &ref, &u0, b % 2 ? 1.5 : 1.0);  // odd b: 1.5 × the box, starts outside it too
    const CandidateContext c{b, 0, {}};
    const auto r = run<Task>(p, o, c, x0, ref, u0);
    const auto rf = run<Task, float>(p, o, c, x0, ref, u0);
    ASSERT_TRUE(host::all_finite(r.u.data(), static_cast<int>(r.u.size())));
    ASSERT_TRUE(host::all_finite(r.x.data(), static_cast<int>(r.x.size())));
    ASSERT_TRUE(std::isfinite(rf.cost));
    const double J0 = J_of<Task>(p, x0, ref, u0);
    EXPECT_LE(r.cost, J0) << Task::kName << " problem " << b;
    EXPECT_EQ(r.cost, J_of<Task>(p, x0, ref, r.u));  // cost and states are the rollout of the returned u
    bool moved = false;
    for (size_t i = 0; i < r.u.size(); ++i) moved = moved || r.u[i] != u0[i];
    if (moved && b % 2 == 0)  // a start inside the box: samples and means (convex combinations) stay in it
      for (size_t i = 0; i < r.u.size(); ++i) {
        const int j = static_cast<int>(i % Task::NU);
        EXPECT_TRUE(r.u[i] >= lb[j] - 1e-12 && r.u[i] <= ub[j] + 1e-12) << Task::kName << " u[" << i << "] = " << r.u[i];
      }
    J_start += J0;
    J_cem += r.cost;
  }
  EXPECT_LT(J_cem, J_start) << Task::kName;
}

TEST(Cem, ToyFiniteInBoundsNeverWorse) { every_task<ToyTask>({0.5}); }
TEST(Cem, CartpoleFiniteInBoundsNeverWorse) { every_task<CartpoleTask>({2.0}); }
TEST(Cem, ReacherFiniteInBoundsNeverWorse) { every_task<ReacherTask>({0.3, 0.3}); }
TEST(Cem, DrivingFiniteInBoundsNeverWorse) { every_task<DrivingTask>({1.0, 0.2}); }

// ---- 4. NaN never passes ---------------------------------------------------------------------------

// Physics that blow up (NaN) once |u| exceeds 10, and a cost that pulls u past it.
struct PoisonTask : test::LqTask<1, 1, 5> {
  template <class S> static void step(const Params& p, const S* x, const S* u, S* xn, S* ua) {
    test::LqTask<1, 1, 5>::step(p, x, u, xn, ua);
    if (std::fabs(double(u[0])) > 10) xn[0] = std::numeric_limits<S>::quiet_NaN();
  }
  template <class S> static S stage_cost(const Params& p, int t, const S* x, const S* u, const S* r) {
    return test::LqTask<1, 1, 5>::stage_cost(p, t, x, u, r) - S(1000) * u[0];
  }
};

TEST(Cem, NonFiniteSamplesAreNeverEliteNorReturnedAndDivergedCandidatesAreDropped) {
  PoisonTask::Params p;
  p.A[0] = 1; p.B[0] = 1; p.Q[0] = 1; p.R[0] = 1e-3; p.Qf[0] = 1; p.lb[0] = -1e9; p.ub[0] = 1e9;
  ProblemBatch<double> pb;
  pb.task = "poison";
  pb.B = 1;
  pb.x0 = {0.0};
  pb.reference.assign(6, 0.0);
  // 0: poisoned from the start; 1: samples straddle the NaN edge at 10 (some of them NaN); 2: far from it.
  std::vector<double> cands = {20, 20, 20, 20, 20, 9, 9, 9, 9, 9, 0, 0, 0, 0, 0};
  SolverOptions o = online_preset("toy", Optimizer::Cem);
  o.cem.iterations = 3;
  o.cem.samples = 16;
  o.cem.init_std = {3.0};
  const auto r = host::solve_task<PoisonTask, double>(p, pb, cands.data(), 3, o, Mode::Multiple, {});
  EXPECT_TRUE(std::isinf(r.cost[0]));
  EXPECT_EQ(r.diverged[0], 1);
  for (int k = 1; k < 3; ++k) {
    EXPECT_TRUE(std::isfinite(r.cost[k])) << k;
    EXPECT_EQ(r.diverged[k], 0) << k;
    EXPECT_LE(r.cost[k], r.initial_cost[k]) << k;
  }
  for (double v : r.controls) EXPECT_TRUE(std::isfinite(v));
  for (double v : r.states) EXPECT_TRUE(std::isfinite(v));
  EXPECT_GE(r.selected[0], 1);

  // Every sample NaN (a start at 9.9 with a huge std): the start comes back unchanged.
  CemOptions co = o.cem;
  co.init_std = {1e6};
  const auto all_nan = run<PoisonTask>(p, co, CandidateContext{}, pb.x0, pb.reference, {9.9, 9.9, 9.9, 9.9, 9.9});
  EXPECT_EQ(all_nan.u, (std::vector<double>{9.9, 9.9, 9.9, 9.9, 9.9}));
  EXPECT_TRUE(std::isfinite(all_nan.cost));
}

// ---- 5. determinism and streams -----------------------------------------------------------------

TEST(Cem, SameSeedSameBitsOtherStreamsDiffer) {
  const ReacherTask::Params p;
  CemOptions o;
  o.samples = 12;
  o.init_std = {0.3, 0.3};
  std::vector<double> x0, ref, u0;
  problem<ReacherTask>(77, &x0, &ref, &u0);
  const auto a = run<ReacherTask>(p, o, CandidateContext{5, 2, {}}, x0, ref, u0);
  const auto b = run<ReacherTask>(p, o, CandidateContext{5, 2, {}}, x0, ref, u0);
  EXPECT_EQ(0, std::memcmp(a.u.data(), b.u.data(), a.u.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(&a.cost, &b.cost, sizeof(double)));
  CemOptions o2 = o;
  o2.seed = 1;
  EXPECT_NE(run<ReacherTask>(p, o2, CandidateContext{5, 2, {}}, x0, ref, u0).u, a.u) << "seed";
  o2.seed = o.seed + (uint64_t{1} << 32);
  EXPECT_NE(run<ReacherTask>(p, o2, CandidateContext{5, 2, {}}, x0, ref, u0).u, a.u) << "seed high word";
  EXPECT_NE(run<ReacherTask>(p, o, CandidateContext{6, 2, {}}, x0, ref, u0).u, a.u) << "problem id";
  EXPECT_NE(run<ReacherTask>(p, o, CandidateContext{5, 3, {}}, x0, ref, u0).u, a.u) << "candidate";
}

TEST(Cem, StreamsNeverMeetMppis) {
  // Same (seed, problem, candidate, round, k, t, j): CEM's draw is not MPPI's.
  int equal = 0;
  for (uint32_t it = 0; it < 4; ++it)
    for (int k = 0; k < 50; ++k)
      equal += contract::cem_standard_normal<ReacherTask>(3, 1, 2, it, k, 4, 1) ==
               contract::mppi_standard_normal<ReacherTask>(3, 1, 2, it, k, 4, 1);
  EXPECT_EQ(equal, 0);
  EXPECT_EQ(contract::cem_standard_normal<ReacherTask>(3, 1, 2, 0, 4, 5, 1),
            philox_normal(3, 1, 2, contract::kCemStreamTag, (4 * ReacherTask::H + 5) * ReacherTask::NU + 1));
}

TEST(Cem, BatchEqualsEachAloneBitForBitThroughMisoSolve) {
  const int B = 6, K = 4;
  const auto pb = sample_problems<float>("reacher", B, 12);
  std::vector<float> cands(static_cast<size_t>(B) * K * ReacherTask::H * ReacherTask::NU);
  for (size_t i = 0; i < cands.size(); ++i) cands[i] = float(0.8 * std::sin(0.37 * i));
  SolverOptions o = online_preset("reacher", Optimizer::Cem);
  o.cem.init_std = {0.3, 0.3};
  const auto all = solve<float>(pb, cands.data(), K, o, Mode::Multiple);
  const size_t per = ReacherTask::H * ReacherTask::NU;
  for (int b = 0; b < B; ++b) {
    ProblemBatch<float> one;
    one.task = pb.task; one.B = 1; one.ids = {pb.ids[b]};
    one.x0.assign(pb.x0.begin() + b * ReacherTask::NX, pb.x0.begin() + (b + 1) * ReacherTask::NX);
    const size_t pr = (ReacherTask::H + 1) * ReacherTask::NX;
    one.reference.assign(pb.reference.begin() + b * pr, pb.reference.begin() + (b + 1) * pr);
    const auto r = solve<float>(one, cands.data() + b * K * per, K, o, Mode::Multiple);
    EXPECT_EQ(0, std::memcmp(r.controls.data(), all.controls.data() + b * K * per, K * per * sizeof(float))) << b;
    EXPECT_EQ(r.selected[0], all.selected[b]);
  }
  const auto again = solve<float>(pb, cands.data(), K, o, Mode::Multiple);
  EXPECT_EQ(0, std::memcmp(again.controls.data(), all.controls.data(), all.controls.size() * sizeof(float)));
}

TEST(Cem, DeadlineStopsAfterOneIteration) {
  const ToyTask::Params p;
  CemOptions o;
  o.iterations = 6;
  o.init_std = {0.4};
  std::vector<double> x0, ref, u0;
  problem<ToyTask>(2, &x0, &ref, &u0);
  CandidateContext c{2, 0, host::Deadline::after_ms(0.001)};
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  const auto late = run<ToyTask>(p, o, c, x0, ref, u0);
  EXPECT_EQ(late.iterations, 1);
  CemOptions one = o;
  one.iterations = 1;
  EXPECT_EQ(late.u, run<ToyTask>(p, one, CandidateContext{2, 0, {}}, x0, ref, u0).u);
  EXPECT_EQ(run<ToyTask>(p, o, CandidateContext{2, 0, {}}, x0, ref, u0).iterations, 6);
}

// ---- 6. options and the table --------------------------------------------------------------------

void expect_invalid(const SolverOptions& o, const std::string& needle) {
  try {
    validate(o, 6, 2, 10);
    ADD_FAILURE() << "accepted; expected '" << needle << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Cem, InvalidOptionsNameTheField) {
  const SolverOptions ok = online_preset("reacher", Optimizer::Cem);
  validate(ok, 6, 2, 10);
  SolverOptions o = ok;
  o.cem.iterations = 0;
  expect_invalid(o, "cem iterations must be >= 1");
  o = ok; o.cem.samples = 0;
  expect_invalid(o, "cem samples must be >= 1");
  o = ok; o.cem.samples = 1 << 30;
  expect_invalid(o, "cem samples too large for the noise counter");
  o = ok; o.cem.elite_fraction = 0;
  expect_invalid(o, "cem elite_fraction must be in (0, 1]");
  o = ok; o.cem.elite_fraction = 1.5;
  expect_invalid(o, "cem elite_fraction");
  o = ok; o.cem.elite_fraction = std::nan("");
  expect_invalid(o, "cem elite_fraction");
  o = ok; o.cem.momentum = -0.1;
  expect_invalid(o, "cem momentum must be in [0, 1]");
  o = ok; o.cem.init_std = {0.1};
  expect_invalid(o, "cem init_std needs one value per control dimension (2)");
  o = ok; o.cem.init_std = {0.1, -1};
  expect_invalid(o, "cem init_std entries must be finite and >= 0");
  // The solver checks the options it is given too.
  CemOptions bad;
  bad.samples = 0;
  std::vector<double> x0, ref, u0;
  problem<ToyTask>(0, &x0, &ref, &u0);
  EXPECT_THROW(run<ToyTask>(ToyTask::Params{}, bad, CandidateContext{}, x0, ref, u0), Error);
}

TEST(Cem, EliteCount) {
  EXPECT_EQ(contract::cem_elite_count(0.1, 3), 1);
  EXPECT_EQ(contract::cem_elite_count(0.1, 30), 3);  // not 4 from 0.1 · 30 rounding up
  EXPECT_EQ(contract::cem_elite_count(0.7, 10), 7);
  EXPECT_EQ(contract::cem_elite_count(1.0, 8), 8);
  EXPECT_EQ(contract::cem_elite_count(1e-9, 8), 1);
  EXPECT_EQ(contract::cem_elite_count(0.25, 24), 6);
}

TEST(OptimizerTable, EveryEnumValueHasOneRowAndNamesRoundTrip) {
  const auto& t = optimizer_table();
  ASSERT_EQ(t.size(), 4u);
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(static_cast<size_t>(t[i].id), i) << "rows in enum order";
    EXPECT_EQ(parse_optimizer(t[i].name), t[i].id);
    EXPECT_EQ(optimizer_name(t[i].id), t[i].name);
    EXPECT_EQ(&optimizer_info(t[i].id), &t[i]);
    EXPECT_TRUE(t[i].cpu) << t[i].name;
    // Presets are valid for every task.
    for (const char* task : {"toy", "cartpole", "reacher", "driving"}) {
      const TaskShape sh = task_shape(task);
      validate(online_preset(task, t[i].id), sh.nx, sh.nu, sh.horizon);
      validate(oracle_preset(task, t[i].id), sh.nx, sh.nu, sh.horizon);
    }
  }
  EXPECT_EQ(parse_optimizer("cem"), Optimizer::Cem);
  EXPECT_EQ(optimizer_names(), "box-ddp, mppi, ilqr, cem");
  try {
    parse_optimizer("sqp");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("box-ddp, mppi, ilqr, cem"), std::string::npos) << e.what();
  }
  EXPECT_THROW(optimizer_info(static_cast<Optimizer>(99)), Error);
  EXPECT_EQ(optimizer_name(static_cast<Optimizer>(99)), "optimizer #99");
  EXPECT_EQ(online_preset("reacher", Optimizer::Cem).cem.samples, 8);
  EXPECT_EQ(oracle_preset("reacher", Optimizer::Cem).cem.iterations, 5);
  // The presets of the paper's optimizers are unchanged.
  const SolverOptions on = online_preset("cartpole", Optimizer::BoxDdp), orc = oracle_preset("cartpole", Optimizer::BoxDdp);
  EXPECT_EQ(on.boxddp.iterations, 2); EXPECT_EQ(on.boxddp.max_linesearch_iter, 1);
  EXPECT_EQ(on.mppi.updates, 1); EXPECT_EQ(on.mppi.samples, 3); EXPECT_EQ(on.ilqr.iterations, 2);
  EXPECT_EQ(orc.boxddp.iterations, 10); EXPECT_EQ(orc.boxddp.max_linesearch_iter, 3);
  EXPECT_EQ(orc.mppi.updates, 1); EXPECT_EQ(orc.mppi.samples, 50); EXPECT_EQ(orc.ilqr.iterations, 20);
}

TEST(OptimizerTable, AnOptimizerOutsideTheTableFailsLoudlyOnTheCpu) {
  const auto pb = sample_problems<float>("toy", 1, 1);
  std::vector<float> cands(ToyTask::H, 0.f);
  SolverOptions o = online_preset("toy", Optimizer::BoxDdp);
  o.optimizer = static_cast<Optimizer>(99);
  try {
    solve<float>(pb, cands.data(), 1, o, Mode::Multiple);
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("optimizer #99"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace miso
