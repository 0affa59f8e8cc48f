// The `miso` command-line tool as a library (target miso::tool), for programs that register their
// own tasks first: register, then hand over to run_tool, and every subcommand knows the new task.
//
//   int main(int argc, char** argv) {
//     my_project::register_my_task();          // miso::register_task<MyTask>(...)
//     return miso::run_tool(argc, argv);
//   }
#pragma once

namespace miso {

//! Parses argv like `miso` and runs the subcommand; returns the exit code (2 on a miso::Error,
//! with the message on stderr). Registers the CUDA backend first where miso was built with it.
int run_tool(int argc, char** argv);

}  // namespace miso
