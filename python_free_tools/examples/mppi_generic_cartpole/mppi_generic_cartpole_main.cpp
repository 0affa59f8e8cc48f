// `mppi-generic-cartpole`: MPPI-Generic's cart-pole example as miso runs it
// (../shared/spec/mppi_generic_cartpole.md): from the zero state (hanging, at rest) toward x = 20 m
// with the pole upright, 5 000 control steps, each one MPPI update of 2 048 samples (noise std 5,
// lambda 0.25) from the previous solution shifted one step (zero-padded), the first control applied
// to the model. Prints the state every --print-every steps, where the pole ends, and the mean time of
// one MPPI iteration (one miso::solve call: upload, rollouts, weights, update, selection; on the GPU
// with the host's transfers, as MPPI-Generic's computeControl is timed). Exit 1 if a state is not finite.
//
//   mppi-generic-cartpole [--steps N] [--samples N] [--backend cpu|cuda] [--seed S] [--print-every N]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "kernels/common/math.hpp"
#include "kernels/solvers/rollout.hpp"
#include "miso/error.hpp"
#include "miso/solve.hpp"
#include "mppi_generic_cartpole_task.hpp"
#include "register_mppi_generic_cartpole.hpp"

#if defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
#include "cuda/device_info.h"
#endif

namespace {

using mppi_generic::CartpoleTask;
constexpr int NX = CartpoleTask::NX, NU = CartpoleTask::NU, H = CartpoleTask::H;

struct Args {
  int steps = 5000, samples = 2048, print_every = 500;
  std::uint64_t seed = 0;
  std::string backend = "cpu";
};

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "mppi-generic-cartpole: %s\n"
               "usage: mppi-generic-cartpole [--steps N (5000)] [--samples N (2048)] [--backend cpu|cuda] [--seed S (0)] "
               "[--print-every N (500; 0: never)]\n",
               why);
  std::exit(2);
}

long long parse_int(const char* flag, const char* s, long long lo) {
  char* end = nullptr;
  const long long v = std::strtoll(s, &end, 10);
  if (end == s || *end != '\0' || v < lo) usage((std::string(flag) + " needs an integer >= " + std::to_string(lo)).c_str());
  return v;
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    if (f == "--help" || f == "-h") usage("the spec's closed loop (../shared/spec/mppi_generic_cartpole.md)");
    if (i + 1 >= argc) usage((f + " needs a value").c_str());
    const char* v = argv[++i];
    if (f == "--steps") a.steps = static_cast<int>(parse_int("--steps", v, 1));
    else if (f == "--samples") a.samples = static_cast<int>(parse_int("--samples", v, 1));
    else if (f == "--print-every") a.print_every = static_cast<int>(parse_int("--print-every", v, 0));
    else if (f == "--seed") a.seed = static_cast<std::uint64_t>(parse_int("--seed", v, 0));
    else if (f == "--backend") a.backend = v;
    else usage(("unknown option " + f).c_str());
  }
  return a;
}

miso::Backend checked_backend(const std::string& name) {
  const miso::Backend b = miso::parse_backend(name);  // throws on anything but cpu | cuda
  if (b != miso::Backend::Cuda) return b;
#if defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
  MISO_CHECK(miso::cuda::visible_device_count() > 0, "--backend cuda: no CUDA device is visible to this process");
#else
  throw miso::Error("--backend cuda: miso was built without CUDA; use --backend cpu");
#endif
  return b;
}

void print_state(const char* what, int step, const float* x) {
  std::printf("%s %5d  x %9.4f  xdot %8.4f  theta %8.4f  thetadot %8.4f\n", what, step, x[0], x[1], x[2], x[3]);
}

}  // namespace

int main(int argc, char** argv) try {
  const Args a = parse(argc, argv);
  const miso::Backend backend = checked_backend(a.backend);
  mppi_generic::register_cartpole_task();
  const miso::SolverOptions opt = mppi_generic::spec_mppi_options(a.samples, a.seed);
  const CartpoleTask::Params p{};

  miso::ProblemBatch<float> pb;
  pb.task = CartpoleTask::kName;
  pb.B = 1;
  pb.x0.assign(NX, 0.f);  // the zero state: cart at the origin, pole hanging, at rest
  double goal[NX];
  mppi_generic::cartpole_goal(goal);
  for (int t = 0; t <= H; ++t)
    for (int i = 0; i < NX; ++i) pb.reference.push_back(static_cast<float>(goal[i]));
  pb.ids = {0};
  std::vector<float> u(H * NU, 0.f);  // the nominal sequence, shifted from step to step

  std::printf("mppi-generic-cartpole: %d steps, %d samples, H %d, sigma %.1f, lambda %.2f, backend %s\n", a.steps,
              a.samples, H, opt.mppi.noise_sigma[0], opt.mppi.lambda, miso::backend_name(backend).c_str());
  double total_ms = 0, first_ms = 0, cost_sum = 0;
  for (int step = 0; step < a.steps; ++step) {
    // A fresh noise stream per control step (the stream id is the step), as MPPI-Generic draws new noise each iteration.
    pb.ids[0] = static_cast<std::uint32_t>(step);
    const auto t0 = std::chrono::steady_clock::now();
    const miso::SolveResult<float> r = miso::solve<float>(pb, u.data(), 1, opt, miso::Mode::Multiple, {}, backend);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    total_ms += ms;
    if (step == 0) first_ms = ms;
    cost_sum += r.cost[0];
    const float* us = r.selected_controls(0);
    float xn[NX];
    CartpoleTask::step<float>(p, pb.x0.data(), us, xn, nullptr);  // the plant: the model itself
    for (int i = 0; i < NX; ++i) pb.x0[i] = xn[i];
    for (int t = 0; t + 1 < H; ++t)  // warm start: shifted one step, the last control 0
      for (int j = 0; j < NU; ++j) u[t * NU + j] = us[(t + 1) * NU + j];
    for (int j = 0; j < NU; ++j) u[(H - 1) * NU + j] = 0.f;
    if (!miso::contract::all_finite(pb.x0.data(), NX)) {
      print_state("diverged at step", step + 1, pb.x0.data());
      return 1;
    }
    if (a.print_every > 0 && (step + 1) % a.print_every == 0) print_state("step", step + 1, pb.x0.data());
  }
  const float* x = pb.x0.data();
  const double upright_error = miso::km::wrap_angle(static_cast<double>(x[2]) - miso::km::kPi);
  print_state("final", a.steps, x);
  std::printf("pole: theta %.4f rad, theta - pi %.4f, wrapped to [-pi, pi) %.4f rad (%s); cart %.3f m from the goal\n",
              x[2], x[2] - miso::km::kPi, upright_error, std::fabs(upright_error) < 0.1 ? "upright" : "not upright",
              x[0] - goal[0]);
  std::printf("mean MPPI iteration: %.3f ms over %d steps (%.3f ms without the first, %.3f ms); mean planned cost %.4g\n",
              total_ms / a.steps, a.steps, a.steps > 1 ? (total_ms - first_ms) / (a.steps - 1) : first_ms, first_ms,
              cost_sum / a.steps);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "mppi-generic-cartpole: %s\n", e.what());
  return 2;
}
