// miso::run_tool (miso/tool.hpp): dispatches to the subcommands registered in commands/*.cpp.
#include <algorithm>
#include <exception>
#include <iostream>

#include "command_registry.hpp"
#include "miso/task_registry.hpp"
#include "miso/tool.hpp"

#if defined(MISO_HAS_CUDA)
#include "cuda/planner/device_step.h"
#include "cuda/solvers/solve.h"
#endif

namespace miso::tools {
std::vector<Command>& command_list() {
  static std::vector<Command> list;
  return list;
}
}  // namespace miso::tools

namespace miso {

int run_tool(int argc, char** argv) {
  using namespace miso::tools;
#if defined(MISO_HAS_CUDA)
  miso::cuda::register_backend();  // --backend cuda: plugs the GPU solvers into miso::solve
  miso::cuda::register_planner_step();  // and the whole MISO step on the device into miso::Planner
#endif
  CLI::App app{"miso: learning multiple initial solutions for trajectory optimization\ntasks: " + registered_task_list()};
  app.require_subcommand(1);
  auto& cmds = command_list();
  std::sort(cmds.begin(), cmds.end(), [](const Command& a, const Command& b) { return a.name < b.name; });
  std::function<int()> action;
  for (auto& c : cmds) {
    CLI::App* sub = app.add_subcommand(c.name, c.help);
    auto act = c.setup(*sub);
    sub->callback([&action, act]() { action = act; });
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // prints the message (help and version: exit 0)
    return rc == 0 ? 0 : 2;      // bad flags exit 2 like every other bad input (CLI11's codes were 105, 106, 114, ...)
  }
  try {
    return action ? action() : 0;
  } catch (const std::exception& e) {
    std::cerr << "miso: error: " << e.what() << "\n";
    return 2;
  }
}

}  // namespace miso
