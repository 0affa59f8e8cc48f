// `miso-unicycle`: the miso tool with the example task registered, so that e.g.
//   miso-unicycle datagen --task unicycle ...   miso-unicycle eval --task unicycle ...
// work exactly like the built-in tasks do with `miso`.
#include "miso/tool.hpp"
#include "register_unicycle.hpp"

int main(int argc, char** argv) {
  unicycle::register_unicycle_task();
  return miso::run_tool(argc, argv);
}
