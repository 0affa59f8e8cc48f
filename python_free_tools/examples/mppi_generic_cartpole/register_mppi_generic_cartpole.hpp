// Registers the example task "mppi_generic_cartpole" (mppi_generic_cartpole_task.hpp) with miso, and
// the spec's MPPI settings (../shared/spec/mppi_generic_cartpole.md). Call register_cartpole_task()
// once, before any miso function sees the name, e.g. first thing in main().
#pragma once

#include <cstdint>

#include "miso/options.hpp"

namespace mppi_generic {

void register_cartpole_task();

//! The problem distribution: a start near the spec's zero state (x, xdot, theta, thetadot drawn
//! from U(+-1), U(+-0.5), U(+-0.3), U(+-0.3)) and the goal (20, 0, pi, 0) on every reference row;
//! x0 (4) and reference (101 x 4) from a seed.
void sample_cartpole_problem(std::uint64_t seed, double* x0, double* reference);

//! The spec's goal row: x = 20 m, at rest, the pole upright (theta = pi).
void cartpole_goal(double* goal /*(4)*/);

//! MPPI-Generic's example settings: 1 update of `samples` (2048) samples, noise std 5, lambda 0.25
//! (alpha = 0 is miso's MPPI: no nominal-mixing term), Philox key `seed`.
miso::SolverOptions spec_mppi_options(int samples = 2048, std::uint64_t seed = 0);

}  // namespace mppi_generic
