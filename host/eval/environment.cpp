// make_environment (host/eval/environment.hpp): the registered task's plant.
#include "host/eval/environment.hpp"

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::host {

std::unique_ptr<Environment> make_environment(const std::string& task, std::uint64_t seed, const std::string& plant) {
  const TaskEntry& t = find_task(task);
  if (plant.empty() || plant == "model") return t.make_plant(seed);
  check_plant(task, plant);
  return t.plants.at(plant)(seed);
}

void check_plant(const std::string& task, const std::string& plant) {
  if (plant.empty() || plant == "model") return;
  const TaskEntry& t = find_task(task);
  MISO_CHECK(t.plants.count(plant) > 0, "task '", task, "' has no plant '", plant, "' (its plants: ", plant_names(task), ")",
             plant == "mujoco" && task == "reacher" ? "; the MuJoCo plant needs miso built with MuJoCo (libmujoco-dev)" : "");
}

std::string plant_names(const std::string& task) {
  std::string s = "model";
  for (const auto& [name, factory] : find_task(task).plants) s += ", " + name;
  return s;
}

}  // namespace miso::host
