// Problem instances per task, reproducible from a seed (spec/reference.md §5, spec/port.md):
// cart-pole and reacher draw the reference's own instances (NumPy's legacy stream), driving comes
// from the procedural scenario generator, the toy always starts at 0.
#pragma once

#include <cstdint>
#include <string>

#include "miso/solve.hpp"

namespace miso {

//! One problem: x0 (NX) and reference ((H+1), NX), in double.
void sample_problem(const std::string& task, std::uint64_t seed, double* x0, double* reference);

//! count problems with seeds first_seed, first_seed+1, ...; ids are the seeds (truncated to 32 bits).
template <class S>
ProblemBatch<S> sample_problems(const std::string& task, int count, std::uint64_t first_seed);

}  // namespace miso
