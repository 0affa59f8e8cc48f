// The MISO step (miso/planner.hpp): plan() is exactly propose -> warm start in front -> solve -> Λ,
// options are checked up front, and MISO*'s warm-start guarantee holds on thousands of instances.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <sys/stat.h>

#include "common/planner_fixtures.hpp"
#include "miso/error.hpp"
#include "miso/evaluate.hpp"
#include "miso/initializer.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/planner.hpp"
#include "miso/sampling.hpp"
#include "miso/task_registry.hpp"
#include "miso/warm_start.hpp"

namespace miso {
namespace {

std::string random_model_dir(const std::string& task, int K, std::uint64_t seed) {
  return test::random_miso_wta_dir("planner_models", task, K, seed, 1, 16);
}

using Batch = test::ProblemsWithWarmStart;
Batch sampled(const std::string& task, int B, std::uint64_t seed) { return test::sampled_with_warm_start(task, B, seed); }

PlannerOptions star_options(const std::string& task, int K, Mode mode) {
  PlannerOptions o = default_planner_options(task);
  o.initializer = "miso-wta-star";
  o.K = K;
  o.models_dir = random_model_dir(task, K, 7);
  o.mode = mode;
  return o;
}

// plan() is the step written out by hand: the model's candidates, the warm start in front, solve, Λ.
TEST(Planner, PlanIsTheStepWrittenOut) {
  for (const std::string task : {"cartpole", "driving", "reacher"}) {
    for (Mode mode : {Mode::Single, Mode::Multiple}) {
      const int K = 5;
      const PlannerOptions o = star_options(task, K, mode);
      const Planner planner(o);
      ASSERT_EQ(planner.candidates_per_problem(), K + 1);
      ASSERT_TRUE(planner.warm_start_is_candidate_0());
      const Batch b = sampled(task, 6, 11);
      const SolveResult<float> r = planner.plan(b.pb, b.ws_u.data(), b.ws_x.data());

      const nn::Model model = nn::load_model(model_path(o.models_dir, task, "miso-wta", K));
      const TaskShape sh = task_shape(task);
      const auto own = nn::predict_candidates(model, b.pb.x0.data(), b.pb.reference.data(), b.ws_u.data(), b.ws_x.data(), 6);
      const auto all = with_warm_start_candidate<float>(own, 6, K, b.ws_u, sh.horizon, sh.nu);
      EXPECT_EQ(planner.candidates(b.pb, b.ws_u.data(), b.ws_x.data()), all) << task;
      const auto want = solve<float>(b.pb, all.data(), K + 1, o.online, mode, violation_selection<float>(0));
      EXPECT_EQ(r.selected, want.selected) << task;
      EXPECT_EQ(r.cost, want.cost) << task;
      EXPECT_EQ(r.controls, want.controls) << task;
      for (float c : r.cost) EXPECT_FALSE(std::isnan(c)) << task;
    }
  }
}

// The warm start alone and the oracle: one candidate, the warm start, solved with their budgets.
TEST(Planner, WarmStartAndOracleSolveTheWarmStart) {
  const Batch b = sampled("cartpole", 4, 3);
  PlannerOptions o = default_planner_options("cartpole");
  const Planner ws(o);
  EXPECT_EQ(ws.candidates_per_problem(), 1);
  EXPECT_FALSE(ws.proposes());
  EXPECT_EQ(ws.candidates(b.pb, b.ws_u.data(), b.ws_x.data()), b.ws_u);
  const auto r = ws.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  EXPECT_EQ(r.cost, solve<float>(b.pb, b.ws_u.data(), 1, o.online, Mode::Single).cost);
  o.initializer = "oracle";
  const Planner oracle(o);
  EXPECT_EQ(oracle.solver().boxddp.iterations, o.oracle.boxddp.iterations);
  const auto ro = oracle.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  EXPECT_EQ(ro.cost, solve<float>(b.pb, b.ws_u.data(), 1, o.oracle, Mode::Single).cost);
  for (int i = 0; i < 4; ++i) EXPECT_LE(ro.cost[i], r.cost[i] + 1e-6f * std::fabs(r.cost[i]));  // more budget, not worse here
}

// MISO*'s guarantee through the planner on thousands of instances: multiple mode, Λ = argmin J, the
// selected solution is never worse than the refined warm start (candidate 0 of the same solve).
TEST(Planner, MisoStarNeverWorseThanWarmStartOnThousands) {
  const int B = 2000, K = 4;
  const Planner planner(star_options("cartpole", K, Mode::Multiple));
  const Batch b = sampled("cartpole", B, 2026);
  const auto r = planner.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  int better = 0;
  for (int i = 0; i < B; ++i) {
    ASSERT_TRUE(std::isfinite(r.selected_cost(i))) << i;
    ASSERT_LE(r.selected_cost(i), r.cost[static_cast<size_t>(i) * (K + 1)]) << i;
    better += r.selected_cost(i) < r.cost[static_cast<size_t>(i) * (K + 1)];
  }
  EXPECT_GT(better, 0);  // the proposals are used, not just the warm start
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Planner, BadOptionsAreNamedBeforeAnySolve) {
  PlannerOptions o = default_planner_options("cartpole");
  o.task = "boat";
  EXPECT_NE(error_of([&] { Planner p(o); }).find("boat"), std::string::npos);
  o = default_planner_options("cartpole");
  o.initializer = "miso-nope";
  EXPECT_NE(error_of([&] { Planner p(o); }).find("miso-nope"), std::string::npos);
  o.initializer = "miso-wta";
  o.K = 0;
  EXPECT_NE(error_of([&] { Planner p(o); }).find("K must be >= 1"), std::string::npos);
  o.K = 4;
  o.models_dir = "/nonexistent";
  EXPECT_NE(error_of([&] { Planner p(o); }).find("/nonexistent"), std::string::npos);  // the model is loaded now
  o = default_planner_options("cartpole");
  o.online.boxddp.iterations = 0;
  EXPECT_NE(error_of([&] { Planner p(o); }).find("iterations"), std::string::npos);
  o = default_planner_options("cartpole");
  o.perturb_sigma = std::nan("");
  EXPECT_NE(error_of([&] { Planner p(o); }).find("sigma"), std::string::npos);
  // problems of another task, and a missing warm start
  const Planner ws(default_planner_options("cartpole"));
  const Batch d = sampled("driving", 2, 1);
  EXPECT_NE(error_of([&] { ws.plan(d.pb, d.ws_u.data(), d.ws_x.data()); }).find("driving"), std::string::npos);
  const Batch c = sampled("cartpole", 2, 1);
  EXPECT_NE(error_of([&] { ws.plan(c.pb, nullptr, nullptr); }).find("warm start"), std::string::npos);
  // the CUDA backend where no CUDA solve is registered (this test registers none): named before any solve
  PlannerOptions cuda = default_planner_options("cartpole");
  cuda.backend = Backend::Cuda;
  EXPECT_NE(error_of([&] { Planner p(cuda); }).find("has no CUDA solve"), std::string::npos);
  // a NaN in a problem is named by the solve API's validation
  Batch bad = c;
  bad.pb.x0[1] = std::nanf("");
  EXPECT_NE(error_of([&] { ws.plan(bad.pb, bad.ws_u.data(), bad.ws_x.data()); }).find("not finite"), std::string::npos);
}

// A backend's whole-step hook (set_cuda_plan_step) gets the host path's input checks: a MISO* warm start that
// is not finite, which the step would copy in as candidate 0 unchecked, is refused before the hook runs, in
// miso::solve's words. The CPU planner stands in for the device step (and the CPU solve for the GPU's), so
// this runs without a GPU; both are unregistered again at the end, whatever happens.
TEST(Planner, DeviceStepHookGetsTheHostChecks) {
  ASSERT_FALSE(has_cuda_plan_step());
  const TaskEntry& cartpole = find_task("cartpole");
  struct Unregister {
    TaskSolveFn<float> f;
    TaskSolveFn<double> d;
    ~Unregister() {
      set_cuda_plan_step(nullptr);
      set_cuda_solve("cartpole", f, d);
    }
  } unregister{cartpole.cuda_solve<float>(), cartpole.cuda_solve<double>()};
  set_cuda_solve("cartpole", cartpole.solve<float>(), cartpole.solve<double>());
  int calls = 0;
  bool warm_start_slot = false;
  set_cuda_plan_step([&](const DevicePlanSetup& s) -> DevicePlanStep {
    warm_start_slot = s.warm_start_slot;
    PlannerOptions host = star_options("cartpole", 4, s.mode);
    auto stand_in = std::make_shared<const Planner>(host);
    return [&calls, stand_in](const ProblemBatch<float>& pb, const float* u, const float* x) {
      ++calls;
      return stand_in->plan(pb, u, x);
    };
  });
  PlannerOptions o = star_options("cartpole", 4, Mode::Multiple);
  o.backend = Backend::Cuda;
  const Planner planner(o);
  ASSERT_TRUE(planner.step_on_device());
  EXPECT_TRUE(warm_start_slot);
  Batch b = sampled("cartpole", 3, 11);
  const auto r = planner.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(r.selected, Planner(star_options("cartpole", 4, Mode::Multiple)).plan(b.pb, b.ws_u.data(), b.ws_x.data()).selected);
  b.ws_u[5] = std::numeric_limits<float>::infinity();  // problem 0, control[5][0]
  const std::string e = error_of([&] { planner.plan(b.pb, b.ws_u.data(), b.ws_x.data()); });
  EXPECT_NE(e.find("problem 0, candidate 0: control[5][0] is not finite"), std::string::npos) << e;
  EXPECT_EQ(calls, 1);  // refused before the hook ran
}

}  // namespace
}  // namespace miso
