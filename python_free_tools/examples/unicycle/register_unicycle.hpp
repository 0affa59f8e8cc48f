// Registers the example task "unicycle" (unicycle_task.hpp) with miso. Call once, before any
// miso function sees the name, e.g. first thing in main().
#pragma once

#include <cstdint>

namespace unicycle {

void register_unicycle_task();

//! The problem distribution: start at the origin heading roughly +x, goal 4 m ahead with a random
//! lateral offset, the obstacle near the midpoint; x0 (5) and reference (21 x 5) from a seed.
void sample_unicycle_problem(std::uint64_t seed, double* x0, double* reference);

}  // namespace unicycle
