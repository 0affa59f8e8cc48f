// The MISO step on the GPU (cuda/planner/device_step.cu) against the CPU planner on fresh random
// problems: the device-built candidates (fused forward, de-standardization, the warm start in slot 0)
// roll out to the CPU's initial costs within the forward's float parity; MISO*'s guarantee holds on
// every problem; the selected costs agree with the CPU's on most problems (the optimizers' float
// branches: tests/cuda/solvers_test.cpp's file comment); a batch size's graph replays bit for bit and
// problems are independent of the batch they sit in. GTEST_SKIP() when no GPU is visible.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sys/stat.h>

#include "common/planner_fixtures.hpp"
#include "cuda/device_info.h"
#include "gpu_test.hpp"
#include "cuda/planner/device_step.h"
#include "cuda/solvers/solve.h"
#include "miso/error.hpp"
#include "miso/evaluate.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/planner.hpp"
#include "miso/sampling.hpp"
#include "miso/task_registry.hpp"
#include "miso/warm_start.hpp"

namespace miso {
namespace {

using test::fresh_seed;

void register_gpu() {
  static const bool once = [] {
    cuda::register_backend();
    cuda::register_planner_step();
    return true;
  }();
  (void)once;
}

std::string random_models(const std::string& task, int K, std::uint64_t seed) {
  return test::random_miso_wta_dir("planner_cuda", task, K, seed, 2, 32);
}

using Batch = test::ProblemsWithWarmStart;
Batch sampled(const std::string& task, int B, std::uint64_t seed) { return test::sampled_with_warm_start(task, B, seed); }

PlannerOptions options(const std::string& task, const std::string& initializer, int K, Mode mode, Backend backend,
                       std::uint64_t seed) {
  PlannerOptions o = default_planner_options(task);
  o.initializer = initializer;
  o.K = K;
  o.models_dir = random_models(task, K, 17);
  o.mode = mode;
  o.backend = backend;
  o.online.mppi.seed = seed;
  return o;
}

double rel(double a, double e) { return std::fabs(a - e) / (1 + std::fabs(e)); }

class PlannerCuda : public ::testing::TestWithParam<std::tuple<std::string, std::string, Mode>> {};

TEST_P(PlannerCuda, MatchesTheCpuPlanner) {
  MISO_REQUIRE_GPU();
  register_gpu();
  const auto [task, initializer, mode] = GetParam();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const int K = 8, B = 48;
  const Planner cpu(options(task, initializer, K, mode, Backend::Cpu, seed));
  const Planner gpu(options(task, initializer, K, mode, Backend::Cuda, seed));
  ASSERT_TRUE(gpu.step_on_device());
  const Batch b = sampled(task, B, seed);
  const auto rc = cpu.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  const auto rg = gpu.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  ASSERT_EQ(rg.K, rc.K);
  ASSERT_EQ(rg.cost.size(), rc.cost.size());
  // The initial candidates: no optimizer branch between them, so pointwise (forward 1e-4, rollout in float).
  for (size_t i = 0; i < rc.initial_cost.size(); ++i)
    EXPECT_LE(rel(rg.initial_cost[i], rc.initial_cost[i]), 1e-3) << "candidate " << i;
  int close = 0;
  for (int p = 0; p < B; ++p) {
    ASSERT_TRUE(std::isfinite(rg.selected_cost(p))) << p;
    if (gpu.warm_start_is_candidate_0() && mode == Mode::Multiple)
      EXPECT_LE(rg.selected_cost(p), rg.cost[static_cast<size_t>(p) * rg.K]) << "MISO* guarantee, problem " << p;
    close += rel(rg.selected_cost(p), rc.selected_cost(p)) <= 1e-3;
  }
  EXPECT_GE(close, B * 8 / 10) << "selected costs within 1e-3 of the CPU's on " << close << " of " << B;
  for (float v : rg.controls) ASSERT_TRUE(std::isfinite(v));
}

INSTANTIATE_TEST_SUITE_P(Tasks, PlannerCuda,
                         ::testing::Values(std::make_tuple("cartpole", "miso-wta-star", Mode::Multiple),
                                           std::make_tuple("cartpole", "miso-wta", Mode::Single),
                                           std::make_tuple("driving", "miso-wta-star", Mode::Multiple),
                                           std::make_tuple("reacher", "miso-wta-star", Mode::Multiple),
                                           std::make_tuple("reacher", "miso-wta", Mode::Single)));

// One graph per batch size, replayed: the same bits every time; a problem's result does not depend
// on the batch around it; growing the buffers (a larger B) and going back gives the same again.
TEST(PlannerCudaGraphs, ReplayAndBatchIndependence) {
  MISO_REQUIRE_GPU();
  register_gpu();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const Planner gpu(options("driving", "miso-wta-star", 8, Mode::Multiple, Backend::Cuda, seed));
  const Batch big = sampled("driving", 64, seed);
  Batch one = big;
  one.pb.B = 1;
  one.pb.x0.resize(5);
  one.pb.reference.resize(41 * 5);
  one.pb.ids = {big.pb.ids.empty() ? 0u : big.pb.ids[0]};
  if (big.pb.ids.empty()) one.pb.ids.clear();
  one.ws_u.resize(80);
  one.ws_x.resize(41 * 5);
  const auto a = gpu.plan(one.pb, one.ws_u.data(), one.ws_x.data());
  const auto a2 = gpu.plan(one.pb, one.ws_u.data(), one.ws_x.data());
  EXPECT_EQ(a.controls, a2.controls);
  EXPECT_EQ(a.cost, a2.cost);
  const auto r = gpu.plan(big.pb, big.ws_u.data(), big.ws_x.data());  // grows the buffers
  for (int k = 0; k < r.K; ++k) EXPECT_EQ(r.cost[k], a.cost[k]) << "candidate " << k << " of problem 0 in a batch of 64";
  EXPECT_EQ(r.selected[0], a.selected[0]);
  const auto a3 = gpu.plan(one.pb, one.ws_u.data(), one.ws_x.data());
  EXPECT_EQ(a3.controls, a.controls);
}

// The forward on the host and the solve on the GPU (device_forward = false) against the whole step
// on the device: the same candidates up to the forward's float parity.
TEST(PlannerCudaGraphs, HostForwardAgreesWithDeviceForward) {
  MISO_REQUIRE_GPU();
  register_gpu();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  PlannerOptions o = options("cartpole", "miso-wta-star", 8, Mode::Multiple, Backend::Cuda, seed);
  const Planner on_device(o);
  o.device_forward = false;
  const Planner host_forward(o);
  EXPECT_TRUE(on_device.step_on_device());
  EXPECT_FALSE(host_forward.step_on_device());
  const Batch b = sampled("cartpole", 32, seed);
  const auto d = on_device.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  const auto h = host_forward.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  for (size_t i = 0; i < d.initial_cost.size(); ++i) EXPECT_LE(rel(d.initial_cost[i], h.initial_cost[i]), 1e-3) << i;
  // the perturbation baselines propose on the host: no device step, the solve still on the GPU
  PlannerOptions p = o;
  p.initializer = "warm-start-perturb";
  p.device_forward = true;
  const Planner perturb(p);
  EXPECT_FALSE(perturb.step_on_device());
  const auto rp = perturb.plan(b.pb, b.ws_u.data(), b.ws_x.data());
  for (int q = 0; q < 32; ++q) EXPECT_TRUE(std::isfinite(rp.selected_cost(q)));
}

// `miso predict --backend cuda`: the device forward's candidates against nn::predict_candidates, for a
// Transformer and an ensemble (the fused forward's 1e-4 parity, through the de-standardization).
TEST(PlannerCudaGraphs, PredictOnDeviceMatchesTheHost) {
  MISO_REQUIRE_GPU();
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  for (const std::string task : {"cartpole", "driving"}) {
    nn::TransformerConfig c = nn::default_config(task, 4);
    c.n_layer = 2;
    c.n_embd = 32;
    const nn::Model multi = nn::make_model(task, c, nn::ModelKind::Transformer, 1, seed % 1000);
    c.K = 1;
    const nn::Model ensemble = nn::make_model(task, c, nn::ModelKind::Ensemble, 5, seed % 1000 + 1);
    const Batch b = sampled(task, 9, seed);
    for (const nn::Model* m : {&multi, &ensemble}) {
      const auto host = nn::predict_candidates(*m, b.pb.x0.data(), b.pb.reference.data(), b.ws_u.data(), b.ws_x.data(), 9);
      const auto dev = cuda::predict_on_device(*m, b.pb.x0.data(), b.pb.reference.data(), b.ws_u.data(), b.ws_x.data(), 9);
      ASSERT_EQ(dev.size(), host.size());
      for (size_t i = 0; i < host.size(); ++i) EXPECT_LE(rel(dev[i], host[i]), 1e-3) << task << " value " << i;
    }
  }
}

// A warm start that is not finite: the device step refuses it as the host path does (there miso::solve
// refuses the candidates made from it), with an error that says "not finite", before anything runs.
TEST(PlannerCudaGraphs, NonFiniteWarmStartsAreRefusedAsOnTheHost) {
  MISO_REQUIRE_GPU();
  register_gpu();
  for (const std::string init : {"miso-wta", "miso-wta-star"}) {
    for (const int poisoned : {0, 1}) {  // 0: a control of the warm start, 1: a state of its rollout
      SCOPED_TRACE(init + (poisoned ? ", a warm-start state" : ", a warm-start control"));
      Batch b = sampled("driving", 2, 5);
      (poisoned ? b.ws_x[7] : b.ws_u[5]) = std::numeric_limits<float>::infinity();
      auto error_of = [&](Backend backend) -> std::string {
        try {
          Planner(options("driving", init, 4, Mode::Multiple, backend, 1)).plan(b.pb, b.ws_u.data(), b.ws_x.data());
        } catch (const Error& e) {
          return e.what();
        }
        return "";
      };
      const std::string host = error_of(Backend::Cpu), device = error_of(Backend::Cuda);
      EXPECT_EQ(host.empty(), device.empty()) << "host: " << host << "\ndevice: " << device;
      if (!device.empty()) EXPECT_NE(device.find("not finite"), std::string::npos) << device;
    }
  }
}

}  // namespace
}  // namespace miso
