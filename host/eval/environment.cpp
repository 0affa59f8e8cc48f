// make_environment (host/eval/environment.hpp): the registered task's plant.
#include "host/eval/environment.hpp"

#include "miso/task_registry.hpp"

namespace miso::host {

std::unique_ptr<Environment> make_environment(const std::string& task, std::uint64_t seed) {
  return find_task(task).make_plant(seed);
}

}  // namespace miso::host
