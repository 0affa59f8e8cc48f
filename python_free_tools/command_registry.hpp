// Subcommands register themselves here: each python_free_tools/commands/<name>.cpp defines one
// MISO_COMMAND, so adding a subcommand touches only its own file and commands/sources.cmake.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "miso/task_registry.hpp"

namespace miso::tools {

struct Command {
  std::string name;
  std::string help;
  //! Adds options to sub and returns the action to run once parsing succeeded (returns exit code).
  std::function<std::function<int()>(CLI::App& sub)> setup;
};

std::vector<Command>& command_list();

//! Help text of a --task option: the tasks registered when the tool started (user tasks included).
inline std::string task_option_help() { return "task, one of: " + ::miso::registered_task_list(); }

struct CommandRegistrar {
  explicit CommandRegistrar(Command c) { command_list().push_back(std::move(c)); }
};

}  // namespace miso::tools

#define MISO_COMMAND_CONCAT2(a, b) a##b
#define MISO_COMMAND_CONCAT(a, b) MISO_COMMAND_CONCAT2(a, b)
//! MISO_COMMAND("solve", "help text", [](CLI::App& sub) { ...; return [=]() { return 0; }; });
#define MISO_COMMAND(name, help, ...) \
  static ::miso::tools::CommandRegistrar MISO_COMMAND_CONCAT(miso_command_, __LINE__){::miso::tools::Command{name, help, __VA_ARGS__}}
