// The device box-DDP's code (cuda/solvers/boxddp.cuh) compiled for the host against the CPU
// reference (miso/solvers/boxddp.hpp, Eigen), on every task, with no GPU: CI checks here that the
// port is the same algorithm (double: every candidate within 1e-7 abs + 1e-6 rel on J, controls,
// states, same iteration counts). In float the two differ only in the summation order of the
// small products, and box-DDP's active set turns that into large differences on a few
// candidates (tests/cuda/solvers_test.cpp's file comment); the float counts are printed, not bound.
#include "cuda/port_on_host.hpp"  // first: defines MISO_DEV for the host

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "common/allclose.hpp"
#include "common/random_candidates.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace miso {
namespace {

using test::random_candidates;

template <class S>
void compare(const std::string& task, int iterations) {
  const std::uint64_t seed = std::random_device{}();
  SCOPED_TRACE(task + " iterations " + std::to_string(iterations) + " seed " + std::to_string(seed));
  const int B = 16, K = 16;
  const auto pb = sample_problems<S>(task, B, seed);
  const auto c = random_candidates<S>(task, B, K, seed);
  SolverOptions o = online_preset(task, Optimizer::BoxDdp);
  o.boxddp.iterations = iterations;
  const auto ref = solve<S>(pb, c.data(), K, o, Mode::Multiple, {}, Backend::Cpu);
  const auto port = test::port_boxddp<S>(pb, c.data(), K, o);
  const TaskShape sh = task_shape(task);
  const size_t n = static_cast<size_t>(B) * K, nu = static_cast<size_t>(sh.horizon) * sh.nu,
               nx = static_cast<size_t>(sh.horizon + 1) * sh.nx;
  if (std::is_same<S, double>::value) {
    const test::Tol t{1e-7, 1e-6};  // tests/cuda/solvers_test.cpp's box-DDP double bound, same reason
    EXPECT_TRUE(test::allclose(port.cost, ref.cost, t)) << "costs";
    EXPECT_TRUE(test::allclose(port.u, ref.controls, t)) << "controls";
    EXPECT_TRUE(test::allclose(port.x, ref.states, t)) << "states";
    EXPECT_EQ(port.iterations, ref.iterations);
    return;
  }
  int bits = 0, far = 0;
  for (size_t i = 0; i < n; ++i) {
    bool same = port.cost[i] == ref.cost[i];
    for (size_t j = 0; j < nu; ++j) same = same && port.u[i * nu + j] == ref.controls[i * nu + j];
    for (size_t j = 0; j < nx; ++j) same = same && port.x[i * nx + j] == ref.states[i * nx + j];
    bits += same;
    far += std::fabs(double(port.cost[i]) - double(ref.cost[i])) > 1e-3 * (1 + std::fabs(double(ref.cost[i])));
  }
  std::cout << "[port] " << task << " float, " << iterations << " iterations: " << bits << " of " << n
            << " candidates bit-equal to the Eigen CPU solver, " << far << " with J apart by > 1e-3 relative\n";
}

// Two controls (reacher, driving) from the second iteration on, with one projected-Newton iteration
// per box QP (the preset): the QP's warm start is the next stage's step, which is often within
// 1e-16 of a bound (the iterate's control sits on the bound, and the step there is a rounding-level
// 0 or 1.1e-16), and pnqp's exact-equality free-set test then decides by rounding. Traced on the
// host (driving, 2026-12-14): stage 13's second step is 1.1e-16 (Eigen) vs 0 (port), stage 12 then
// reads it as free vs clamped, and J ends 8619 vs 18549; 52 of 256 candidates moved J by > 1e-3.
// (With 3 Newton iterations per QP most of this goes away, J within 1.4e-13 relative, but controls
// still differ by up to ~1e-5 on some candidates through the QP's conditioning.) So two-control
// tasks are compared after one iteration here, as on the GPU.
TEST(BoxDdpPortOnHost, DoubleIsTheReferenceAlgorithm) {
  for (const auto& task : builtin_task_names()) {
    compare<double>(task, 1);
    // One control: also the preset's 2 iterations. (At 5, about 1 candidate in 3000 lands on another
    // active set the same way; seen: cart-pole J 14.29 vs 11.59.)
    if (task_shape(task).nu == 1) compare<double>(task, 2);
  }
}
TEST(BoxDdpPortOnHost, FloatSummationOrderCounts) {
  for (const auto& task : builtin_task_names()) compare<float>(task, 2);
}

}  // namespace
}  // namespace miso
