// The optimizer flags shared by `miso solve`, `miso rollout` (and later `miso eval`), mapped onto
// miso::SolverOptions: the paper's online preset for the task, then any flag given overrides it.
#pragma once

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <vector>

#include "miso/options.hpp"

namespace miso::tools {

//! Unset (std::nullopt, or an empty --noise-sigma / --init-std) keeps the preset's value; a given value
//! is checked by make_solver_options with the options' own validation (miso::validate), naming the flag.
struct SolverFlags {
  std::string optimizer;          // empty: the task's default optimizer
  std::string preset = "online";  // online | oracle
  std::optional<int> iters, linesearch, samples;
  std::vector<double> noise_sigma, init_std;
  std::optional<double> lambda, elite_fraction, momentum;
  double budget_ms = 0;
  unsigned long long seed = 0;
};

//! seed_flag names the MPPI / CEM noise seed's option ("--seed" for solve; rollout uses --seed for episodes).
void add_solver_flags(CLI::App& app, SolverFlags& f, const std::string& seed_flag = "--seed");
SolverOptions make_solver_options(const SolverFlags& f, const std::string& task);

}  // namespace miso::tools
