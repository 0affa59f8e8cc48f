// Sequential evaluation: the closed loop, warm starts, statistics and determinism.
#include <gtest/gtest.h>

#include <cmath>

#include "host/eval/environment.hpp"
#include "miso/error.hpp"
#include "miso/initializer.hpp"
#include "miso/sequential.hpp"
#include "miso/tasks.hpp"
#include "miso/warm_start.hpp"

namespace miso {
namespace {

// An initializer that proposes `values` zeros (the warm start not added): K = 1 when values = H * NU.
std::string zeros_initializer(int values, int k) {
  const std::string name = "test-zeros-" + std::to_string(values) + "-" + std::to_string(k);
  if (has_initializer(name)) return name;
  InitializerEntry e;
  e.name = name;
  e.proposes = k == 1 ? CandidateCount::One : CandidateCount::K;
  e.make = [values](const InitializerSetup&) -> Proposer {
    return [values](const InitializerInput& in) { return std::vector<float>(static_cast<size_t>(in.B) * values, 0.f); };
  };
  register_initializer(std::move(e));
  return name;
}

TEST(Sequential, MeanAndStandardError) {
  double m = 0, se = 0;
  mean_and_se({1, 2, 3, 4}, &m, &se);
  EXPECT_DOUBLE_EQ(m, 2.5);
  EXPECT_NEAR(se, std::sqrt(5.0 / 3.0) / 2.0, 1e-15);  // sample std sqrt(5/3), n = 4
  mean_and_se({7}, &m, &se);
  EXPECT_DOUBLE_EQ(se, 0.0);
}

TEST(Sequential, EveryTaskRunsDeterministically) {
  for (const auto& task : builtin_task_names()) {
    SequentialOptions o;
    o.task = task;
    o.episodes = 3;
    o.steps = task == "toy" ? 5 : 12;
    o.planner = default_planner_options(task);
    const auto a = run_sequential(o), b = run_sequential(o);
    ASSERT_EQ(a.n, 3);
    for (int e = 0; e < 3; ++e) {
      ASSERT_EQ(a.episodes[e].step_costs.size(), static_cast<size_t>(o.steps));
      EXPECT_EQ(a.episodes[e].step_costs, b.episodes[e].step_costs) << task;
      for (double c : a.episodes[e].step_costs) EXPECT_TRUE(std::isfinite(c)) << task;
    }
    EXPECT_TRUE(std::isfinite(a.mean));
  }
}

// The warm start helps: on cart-pole, the closed loop with the warm start does better than
// restarting every step from zeros (the reference's premise for using it).
TEST(Sequential, WarmStartBeatsColdStartOnCartpole) {
  SequentialOptions o;
  o.task = "cartpole";
  o.episodes = 40;
  o.planner.online = online_preset("cartpole", Optimizer::BoxDdp);
  const auto warm = run_sequential(o);
  o.planner.initializer = zeros_initializer(9, 1);
  const auto cold = run_sequential(o);
  EXPECT_LT(warm.mean, cold.mean);
}

// The closed loop plans through the planner it is given: the same episodes as one made from the options.
TEST(Sequential, AGivenPlannerEqualsTheOptionsPlanner) {
  SequentialOptions o;
  o.task = "driving";
  o.episodes = 2;
  o.steps = 6;
  o.planner = default_planner_options("driving");
  o.planner.initializer = "warm-start-perturb";
  o.planner.K = 3;
  o.planner.mode = Mode::Multiple;
  const auto a = run_sequential(o);
  const auto b = run_sequential(o, Planner(o.planner));
  for (int e = 0; e < 2; ++e) EXPECT_EQ(a.episodes[e].step_costs, b.episodes[e].step_costs);
  for (int s : a.episodes[0].selected) EXPECT_TRUE(s >= 0 && s < 3);
  o.planner.task = "cartpole";  // a planner for another task is refused
  EXPECT_THROW(run_sequential(o), Error);
  PlannerOptions other = default_planner_options("cartpole");
  EXPECT_THROW(run_sequential(o, Planner(other)), Error);
}

TEST(Sequential, ShiftedWarmStart) {
  // Cart-pole: shift by one, zero-pad, states not re-simulated.
  std::vector<double> u(9), x(40), wu(9), wx(40), x0(4, 0.5);
  for (int i = 0; i < 9; ++i) u[i] = i + 1;
  for (int i = 0; i < 40; ++i) x[i] = 100 + i;
  shift_warm_start<double>("cartpole", u.data(), x.data(), x0.data(), wu.data(), wx.data());
  EXPECT_EQ(wu[0], 2);
  EXPECT_EQ(wu[7], 9);
  EXPECT_EQ(wu[8], 0);
  EXPECT_EQ(wx[0], 104);
  EXPECT_EQ(wx[35], 139);
  EXPECT_EQ(wx[36], 0);
  // Driving: shifted inputs re-simulated from x0 with clipping.
  std::vector<double> du(80, 5.0), dx(205, 0.0), dwu(80), dwx(205), z0 = {0, 0, 0, 10, 0};
  shift_warm_start<double>("driving", du.data(), dx.data(), z0.data(), dwu.data(), dwx.data());
  EXPECT_EQ(dwu[0], 3.0);   // accel clipped to 3
  EXPECT_EQ(dwu[1], 0.5);   // steering rate clipped to 0.5
  EXPECT_EQ(dwu[78], 0.0);  // zero-padded last row
  EXPECT_EQ(dwx[0], 0.0);
  EXPECT_NEAR(dwx[5 + 3], 10.6, 1e-12);  // v after one step of 3 m/s^2
  EXPECT_EQ(with_warm_start_candidate<double>({1, 2, 3, 4}, 2, 1, {9, 8, 7, 6}, 2, 1),
            (std::vector<double>{9, 8, 1, 2, 7, 6, 3, 4}));
}

TEST(Sequential, DrivingPlantFollowsItsReference) {
  auto env = host::make_environment("driving", 5);
  std::vector<double> x0(5), ref(205);
  env->observe(x0.data(), ref.data());
  for (int i = 0; i < 2; ++i) EXPECT_NEAR(ref[i], x0[i], 2.0);  // row 0 is the ego's projection
  const std::vector<double> u(80, 0.0), x(205, 0.0);
  env->step(u.data(), x.data());
  std::vector<double> x1(5), ref1(205);
  env->observe(x1.data(), ref1.data());
  EXPECT_NEAR(std::hypot(x1[0] - x0[0], x1[1] - x0[1]), x0[3] * 0.1, 1e-9);  // coasts 0.1 s
}

TEST(Sequential, BadOptionsAreRejected) {
  SequentialOptions o;
  o.task = "cartpole";
  o.episodes = 0;
  EXPECT_THROW(run_sequential(o), Error);
  o.episodes = 1;
  o.task = "boat";
  EXPECT_THROW(run_sequential(o), Error);
  o.task = "cartpole";
  o.planner.initializer = zeros_initializer(3, 2);  // 3 values where K * H * NU = 2 * 9 * 1 are due
  o.planner.K = 2;
  EXPECT_THROW(run_sequential(o), Error);
  o.planner.initializer = "no-such-initializer";
  EXPECT_THROW(run_sequential(o), Error);
}

}  // namespace
}  // namespace miso
