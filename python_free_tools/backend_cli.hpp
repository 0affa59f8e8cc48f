// `--backend cpu|cuda`, the same flag on solve, predict, rollout, eval, datagen and demo.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "miso/solve.hpp"

namespace miso::tools {

//! Adds --backend (default cpu) bound to `backend`.
void add_backend_flag(CLI::App& app, std::string& backend);

//! "cpu" or "cuda" -> Backend. cuda fails here, naming the reason, when this miso was built without
//! CUDA or no CUDA device is visible to the process (before anything runs or is written).
Backend checked_backend(const std::string& backend);

}  // namespace miso::tools
