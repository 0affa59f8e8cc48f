// Closed-loop plants per task, from the registry: cart-pole, reacher and the toy execute on their own
// model (the reference's plant is the model, §9); driving runs a procedural scenario on nuPlan's
// low-pass bicycle plant at 0.1 s with the reference re-planned every step (spec/port.md).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "miso/environment.hpp"

namespace miso::host {

using ::miso::Environment;

//! The plant of an episode of `task` from its seed: TaskEntry::make_plant when `plant` is empty or
//! "model", else the task's plant of that name (TaskEntry::plants); throws miso::Error naming the
//! plants the task has otherwise.
std::unique_ptr<Environment> make_environment(const std::string& task, std::uint64_t seed, const std::string& plant = "");
//! Throws that miso::Error unless `plant` names one of the task's plants (empty: the task's own).
void check_plant(const std::string& task, const std::string& plant);
//! "model" and the task's other plants, for messages and --help.
std::string plant_names(const std::string& task);

}  // namespace miso::host
