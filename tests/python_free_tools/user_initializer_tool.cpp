// The `miso` tool with one initializer of the program's own registered first, as a user's program
// would do it (miso/initializer.hpp, miso/tool.hpp): `eval --help` lists it and `eval --methods`
// runs it beside the built-ins (tests.cmake runs both).
#include <vector>

#include "miso/initializer.hpp"
#include "miso/tool.hpp"

int main(int argc, char** argv) {
  miso::InitializerEntry e;
  e.name = "user-zero-star";
  e.description = "all-zero controls, and the warm start as candidate 0";
  e.proposes = miso::CandidateCount::One;
  e.with_warm_start = true;
  e.make = [](const miso::InitializerSetup& s) -> miso::Proposer {
    const size_t per = static_cast<size_t>(s.shape.horizon) * s.shape.nu;
    return [per](const miso::InitializerInput& in) { return std::vector<float>(in.B * per, 0.f); };
  };
  miso::register_initializer(std::move(e));
  return miso::run_tool(argc, argv);
}
