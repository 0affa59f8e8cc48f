// miso::solve: batching equals solving alone (bit for bit), the warm-start guarantee on 10 000
// sampled instances per task in both modes, selection functions, bad input, divergence fallback.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <random>

#include "common/allclose.hpp"
#include "common/lq_task.hpp"
#include "miso/solvers/solve_task.hpp"
#include "miso/error.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace miso {
namespace {

// K random candidates per problem inside the control box (plus some outside it for the box-free tasks).
std::vector<float> random_candidates(const std::string& task, int B, int K, std::uint64_t seed) {
  const TaskShape sh = task_shape(task);
  std::vector<double> lb(sh.nu), ub(sh.nu);
  with_builtin_task(task, [&](auto t) {
    using T = decltype(t);
    T::template control_bounds<double>(typename T::Params{}, lb.data(), ub.data());
  });
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> d(0, 1);
  std::vector<float> c(static_cast<size_t>(B) * K * sh.horizon * sh.nu);
  for (size_t i = 0; i < c.size(); ++i) {
    const int j = static_cast<int>(i % sh.nu);
    c[i] = float(lb[j] + (ub[j] - lb[j]) * d(g));
  }
  return c;
}

ProblemBatch<float> slice(const ProblemBatch<float>& pb, int b) {
  const TaskShape sh = task_shape(pb.task);
  ProblemBatch<float> one;
  one.task = pb.task;
  one.B = 1;
  one.x0.assign(pb.x0.begin() + b * sh.nx, pb.x0.begin() + (b + 1) * sh.nx);
  const size_t per = static_cast<size_t>(sh.horizon + 1) * sh.nx;
  one.reference.assign(pb.reference.begin() + b * per, pb.reference.begin() + (b + 1) * per);
  one.ids = {pb.ids[b]};
  return one;
}

class SolveAllTasks : public ::testing::TestWithParam<std::tuple<std::string, Optimizer, Mode>> {};

TEST_P(SolveAllTasks, BatchEqualsEachProblemAloneBitForBit) {
  const auto [task, opt, mode] = GetParam();
  const TaskShape sh = task_shape(task);
  const int B = 7, K = 5;
  const auto pb = sample_problems<float>(task, B, 100);
  const auto cands = random_candidates(task, B, K, 1);
  const SolverOptions o = online_preset(task, opt);
  const auto all = solve<float>(pb, cands.data(), K, o, mode);
  const size_t per_u = static_cast<size_t>(sh.horizon) * sh.nu;
  for (int b = 0; b < B; ++b) {
    const auto one = solve<float>(slice(pb, b), cands.data() + b * K * per_u, K, o, mode);
    ASSERT_EQ(one.selected[0], all.selected[b]);
    for (int k = 0; k < K; ++k) {
      const size_t i = static_cast<size_t>(b) * K + k;
      ASSERT_EQ(std::memcmp(&one.cost[k], &all.cost[i], sizeof(float)), 0) << "problem " << b << " candidate " << k;
      ASSERT_EQ(std::memcmp(one.controls.data() + k * per_u, all.controls.data() + i * per_u, per_u * sizeof(float)), 0);
    }
  }
  // Same inputs, same bits (determinism, including MPPI's counter-based noise).
  const auto again = solve<float>(pb, cands.data(), K, o, mode);
  ASSERT_EQ(std::memcmp(again.controls.data(), all.controls.data(), all.controls.size() * sizeof(float)), 0);
  ASSERT_EQ(again.selected, all.selected);
}

// The guarantee: with the warm start among the candidates, the selected cost is never worse than the
// warm start's (single mode: on the initial costs that Λ sees; multiple mode: on the final costs).
TEST_P(SolveAllTasks, WarmStartGuaranteeOnTenThousandInstances) {
  const auto [task, opt, mode] = GetParam();
  const int B = 10000, K = 4;  // 3 random candidates + the warm start as candidate 3
  static std::map<std::string, ProblemBatch<float>> cache;  // driving scenarios take ms each: sample once
  if (!cache.count(task)) cache[task] = sample_problems<float>(task, B, 1000000);
  const auto& pb = cache[task];
  const auto cands = random_candidates(task, B, K, 2);
  const SolverOptions o = online_preset(task, opt);
  const auto r = solve<float>(pb, cands.data(), K, o, mode);
  int violations = 0;
  for (int b = 0; b < B; ++b) {
    const size_t ws = static_cast<size_t>(b) * K + (K - 1), sel = static_cast<size_t>(b) * K + r.selected[b];
    for (int k = 0; k < K; ++k) ASSERT_TRUE(std::isfinite(r.cost[b * K + k])) << "problem " << b;
    if (mode == Mode::Single) violations += r.initial_cost[sel] > r.initial_cost[ws];
    else violations += r.cost[sel] > r.cost[ws];
  }
  EXPECT_EQ(violations, 0);
  for (float v : r.controls) ASSERT_TRUE(std::isfinite(v));
  for (float v : r.states) ASSERT_TRUE(std::isfinite(v));
}

std::string param_name(const ::testing::TestParamInfo<SolveAllTasks::ParamType>& info) {
  std::string n = std::get<0>(info.param) + "_" + optimizer_name(std::get<1>(info.param)) + "_" +
                  mode_name(std::get<2>(info.param));
  for (auto& c : n) if (c == '-') c = '_';
  return n;
}

INSTANTIATE_TEST_SUITE_P(PaperPairs, SolveAllTasks,
                         ::testing::Combine(::testing::Values("cartpole"), ::testing::Values(Optimizer::BoxDdp),
                                            ::testing::Values(Mode::Single, Mode::Multiple)), param_name);
INSTANTIATE_TEST_SUITE_P(Reacher, SolveAllTasks,
                         ::testing::Combine(::testing::Values("reacher"), ::testing::Values(Optimizer::Mppi),
                                            ::testing::Values(Mode::Single, Mode::Multiple)), param_name);
INSTANTIATE_TEST_SUITE_P(Driving, SolveAllTasks,
                         ::testing::Combine(::testing::Values("driving"), ::testing::Values(Optimizer::Ilqr),
                                            ::testing::Values(Mode::Single, Mode::Multiple)), param_name);
INSTANTIATE_TEST_SUITE_P(Toy, SolveAllTasks,
                         ::testing::Combine(::testing::Values("toy"), ::testing::Values(Optimizer::BoxDdp),
                                            ::testing::Values(Mode::Single, Mode::Multiple)), param_name);

// Every optimizer on every task: finite results and a selection (users will try other pairs).
TEST(Solve, EveryOptimizerRunsOnEveryTask) {
  for (const auto& task : builtin_task_names())
    for (Optimizer opt : {Optimizer::BoxDdp, Optimizer::Mppi, Optimizer::Ilqr}) {
      const int B = 16, K = 3;
      const auto pb = sample_problems<float>(task, B, 5);
      const auto cands = random_candidates(task, B, K, 3);
      const auto r = solve<float>(pb, cands.data(), K, oracle_preset(task, opt), Mode::Multiple);
      for (int b = 0; b < B; ++b) {
        ASSERT_GE(r.selected[b], 0);
        ASSERT_TRUE(std::isfinite(r.selected_cost(b))) << task << " " << optimizer_name(opt);
      }
    }
}

TEST(Solve, SelectionFunctions) {
  const std::string task = "cartpole";
  const int B = 1, K = 3;
  const auto pb = sample_problems<float>(task, B, 9);
  // Candidate 0 is far outside the box (the dynamics clamp it, the cost barely sees it).
  std::vector<float> cands(K * 9, 0.f);
  for (int t = 0; t < 9; ++t) { cands[t] = 50.f; cands[9 + t] = 1.f; cands[18 + t] = -1.f; }
  const SolverOptions o = online_preset(task, Optimizer::BoxDdp);
  Selection<float> pen;
  pen.kind = Selection<float>::Kind::CostPlusViolation;
  pen.beta = 1e6;
  const auto r = solve<float>(pb, cands.data(), K, o, Mode::Single, pen);
  EXPECT_NE(r.selected[0], 0);  // the violation term rules candidate 0 out
  Selection<float> custom;
  custom.kind = Selection<float>::Kind::Custom;
  custom.score = [](const CandidateView<float>& c) { return c.candidate == 2 ? 0.0 : 1.0; };
  EXPECT_EQ(solve<float>(pb, cands.data(), K, o, Mode::Multiple, custom).selected[0], 2);
  custom.score = nullptr;
  EXPECT_THROW(solve<float>(pb, cands.data(), K, o, Mode::Multiple, custom), Error);
}

TEST(Solve, SingleModeRefinesOnlyTheSelectedCandidate) {
  const std::string task = "driving";
  const int B = 4, K = 3;
  const auto pb = sample_problems<float>(task, B, 77);
  const auto cands = random_candidates(task, B, K, 4);
  const auto r = solve<float>(pb, cands.data(), K, online_preset(task, Optimizer::Ilqr), Mode::Single);
  for (int b = 0; b < B; ++b)
    for (int k = 0; k < K; ++k) {
      const size_t i = static_cast<size_t>(b) * K + k;
      if (k == r.selected[b]) {
        EXPECT_EQ(r.iterations[i], 2);
      } else {
        EXPECT_EQ(r.iterations[i], 0);
        EXPECT_EQ(r.cost[i], r.initial_cost[i]);
      }
      // Λ picked the lowest initial cost.
      EXPECT_LE(r.initial_cost[b * K + r.selected[b]], r.initial_cost[i]);
    }
}

TEST(Solve, BadInputIsRejectedWithTheFieldNamed) {
  auto pb = sample_problems<float>("cartpole", 2, 0);
  const auto cands = random_candidates("cartpole", 2, 1, 0);
  const SolverOptions o = online_preset("cartpole", Optimizer::BoxDdp);
  auto expect_error = [&](const ProblemBatch<float>& p, const std::vector<float>& c, int K, const SolverOptions& so,
                          const std::string& needle) {
    try {
      solve<float>(p, c.data(), K, so, Mode::Single);
      ADD_FAILURE() << "no error for " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  auto bad = pb;
  bad.x0[5] = std::numeric_limits<float>::quiet_NaN();
  expect_error(bad, cands, 1, o, "problem 1: state[1] is not finite");
  bad = pb;
  bad.x0.pop_back();
  expect_error(bad, cands, 1, o, "x0 has 7 values");
  bad = pb;
  bad.reference[3] = std::numeric_limits<float>::infinity();
  expect_error(bad, cands, 1, o, "reference[0][3] is not finite");
  auto c = cands;
  c[10] = std::numeric_limits<float>::infinity();
  expect_error(pb, c, 1, o, "problem 1, candidate 0: control[1][0] is not finite");
  bad = pb;
  bad.task = "boat";
  expect_error(bad, cands, 1, o, "unknown task 'boat'");
  SolverOptions so = o;
  so.boxddp.iterations = 0;
  expect_error(pb, cands, 1, so, "box-ddp iterations must be >= 1");
  so = o;
  so.mppi.noise_sigma = {0.1, 0.2};
  expect_error(pb, cands, 1, so, "noise_sigma needs one value per control dimension");
  so = o;
  so.ilqr.state_trust_region = {1, 1};
  expect_error(pb, cands, 1, so, "state_trust_region needs one value per state dimension (4)");
  expect_error(pb, cands, 0, o, "K must be >= 1");
  EXPECT_THROW(parse_optimizer("sqp"), Error);
  EXPECT_THROW(parse_mode("parallel"), Error);
}

// A task whose physics blow up (NaN) once |u| exceeds 10, with a cost that pulls u far past it:
// iLQR's full step lands there, so its output is non-finite and must be dropped.
struct PoisonTask : test::LqTask<1, 1, 5> {
  template <class S> static void step(const Params& p, const S* x, const S* u, S* xn, S* ua) {
    test::LqTask<1, 1, 5>::step(p, x, u, xn, ua);
    if (std::fabs(double(u[0])) > 10) xn[0] = std::numeric_limits<S>::quiet_NaN();
  }
  template <class S> static S stage_cost(const Params& p, int t, const S* x, const S* u, const S* r) {
    return test::LqTask<1, 1, 5>::stage_cost(p, t, x, u, r) - S(1000) * u[0];
  }
  template <class S> static void stage_cost_derivatives(const Params& p, int t, const S* x, const S* u, const S* r,
                                                        S* lx, S* lu, S* lxx, S* luu, S* lux) {
    test::LqTask<1, 1, 5>::stage_cost_derivatives(p, t, x, u, r, lx, lu, lxx, luu, lux);
    lu[0] = lu[0] - S(1000);
  }
};

TEST(Solve, DivergedCandidatesAreDroppedAndNeverSelected) {
  PoisonTask::Params p;
  p.A[0] = 1; p.B[0] = 1; p.Q[0] = 1; p.R[0] = 1e-3; p.Qf[0] = 1; p.lb[0] = -1e9; p.ub[0] = 1e9;
  ProblemBatch<double> pb;
  pb.task = "poison";
  pb.B = 1;
  pb.x0 = {0.0};
  pb.reference.assign(6, 0.0);
  // Candidate 0 is poisoned from the start, candidate 1 diverges under iLQR.
  std::vector<double> cands = {20, 20, 20, 20, 20, 0, 0, 0, 0, 0};
  SolverOptions o = online_preset("toy", Optimizer::Ilqr);
  o.ilqr.state_trust_region = {0};
  o.ilqr.input_trust_region = {0};
  const auto r = host::solve_task<PoisonTask, double>(p, pb, cands.data(), 2, o, Mode::Multiple, {});
  EXPECT_TRUE(std::isinf(r.cost[0]));
  EXPECT_EQ(r.diverged[1], 1);
  EXPECT_EQ(r.selected[0], 1);
  EXPECT_TRUE(std::isfinite(r.cost[1]));
  EXPECT_EQ(r.cost[1], r.initial_cost[1]);  // the fallback is the candidate's own rollout
  for (double v : r.controls) EXPECT_TRUE(std::isfinite(v));
  for (double v : r.states) EXPECT_TRUE(std::isfinite(v));
  EXPECT_EQ(r.diverged[0], 1);
}

TEST(Solve, WallClockBudgetRunsAtLeastOneIteration) {
  const auto pb = sample_problems<float>("driving", 2, 3);
  const auto cands = random_candidates("driving", 2, 2, 5);
  SolverOptions o = oracle_preset("driving", Optimizer::Ilqr);
  o.ilqr.iterations = 1000000;
  o.wall_ms = 1e-6;  // passes immediately: exactly one iteration each
  const auto r = solve<float>(pb, cands.data(), 2, o, Mode::Multiple);
  for (int it : r.iterations) EXPECT_EQ(it, 1);
  o.wall_ms = 5;  // a real budget: stops long before the cap
  const auto r2 = solve<float>(pb, cands.data(), 2, o, Mode::Multiple);
  for (int it : r2.iterations) {
    EXPECT_GE(it, 1);
    EXPECT_LT(it, 1000000);
  }
}

}  // namespace
}  // namespace miso
