// The `miso` tool: the built-in tasks only (a program with its own tasks registers them and calls
// miso::run_tool itself; python_free_tools/examples/unicycle/unicycle_main.cpp).
#include "miso/tool.hpp"

int main(int argc, char** argv) { return miso::run_tool(argc, argv); }
