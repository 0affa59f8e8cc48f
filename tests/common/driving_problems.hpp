// Sampled driving problems for the iLQR tests (ilqr_test, ilqr_lanes_test): a smooth reference from
// sinusoidal acceleration and curvature profiles, a start state off it, and zero or smooth initial
// controls, from a portable RNG (mt19937_64 is fully specified, std's distributions are not).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

#include "kernels/common/math.hpp"
#include "kernels/tasks/driving.hpp"

namespace miso::test {

//! Portable uniform numbers: mt19937_64 is fully specified, std's distributions are not.
struct TestRng {
  std::mt19937_64 g;
  explicit TestRng(std::uint64_t seed) : g(seed) {}
  double uniform(double lo = 0.0, double hi = 1.0) { return lo + (hi - lo) * double(g() >> 11) * 0x1.0p-53; }
  double normal() {  // Box-Muller
    const double a = uniform(1e-300, 1.0), b = uniform();
    return std::sqrt(-2.0 * std::log(a)) * std::cos(2.0 * km::kPi * b);
  }
};

struct DrivingProblem {
  static constexpr int NX = DrivingTask::NX, NU = DrivingTask::NU, H = DrivingTask::H;
  double x0[NX], ref[(H + 1) * NX], u0[H * NU];
};

//! A smooth reference from sinusoidal acceleration and curvature profiles integrated by a
//! kinematic bicycle, headings anywhere (so wrapping matters), a start state off the reference, and
//! initial controls that are zero or smooth random (clipped by the solver's first rollout).
inline DrivingProblem sample_driving_problem(TestRng& rng, const DrivingTask::Params& p) {
  DrivingProblem pr;
  double px = rng.uniform(-5, 5), py = rng.uniform(-5, 5), h = rng.uniform(-km::kPi, km::kPi);
  double v = rng.uniform(0.0, 15.0);
  const double a_amp = rng.uniform(0, 1.5), a_w = rng.uniform(0.05, 0.5), a_ph = rng.uniform(0, 6.3);
  const double k0 = rng.uniform(-0.05, 0.05), k_amp = rng.uniform(0, 0.08), k_w = rng.uniform(0.05, 0.5),
               k_ph = rng.uniform(0, 6.3);
  for (int t = 0; t <= DrivingProblem::H; ++t) {
    const double kappa = k0 + k_amp * std::sin(k_w * t + k_ph);
    double* r = pr.ref + t * DrivingProblem::NX;
    r[0] = px; r[1] = py; r[2] = h; r[3] = v; r[4] = std::atan(kappa * p.wheelbase);
    px += v * std::cos(h) * p.dt;
    py += v * std::sin(h) * p.dt;
    h = km::wrap_angle(h + v * kappa * p.dt);
    v = std::max(0.0, v + a_amp * std::sin(a_w * t + a_ph) * p.dt);
  }
  pr.x0[0] = pr.ref[0] + rng.uniform(-1.5, 1.5);
  pr.x0[1] = pr.ref[1] + rng.uniform(-1.5, 1.5);
  pr.x0[2] = km::wrap_angle(pr.ref[2] + rng.uniform(-0.4, 0.4));
  pr.x0[3] = std::max(0.0, pr.ref[3] + rng.uniform(-2, 2));
  pr.x0[4] = std::clamp(pr.ref[4] + rng.uniform(-0.2, 0.2), -1.0, 1.0);
  const bool zero = rng.uniform() < 0.3;
  const double ua = rng.uniform(0, 4), uw = rng.uniform(0.05, 0.6), uph = rng.uniform(0, 6.3);
  const double ur = rng.uniform(0, 0.7), rw = rng.uniform(0.05, 0.6), rph = rng.uniform(0, 6.3);
  for (int t = 0; t < DrivingProblem::H; ++t) {
    pr.u0[t * DrivingProblem::NU + 0] = zero ? 0.0 : ua * std::sin(uw * t + uph);
    pr.u0[t * DrivingProblem::NU + 1] = zero ? 0.0 : ur * std::sin(rw * t + rph);
  }
  return pr;
}

}  // namespace miso::test
