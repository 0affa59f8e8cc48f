// The built-in task types (kernels/tasks/) and, for code that wants all four at compile time (tests,
// benchmarks), with_builtin_task(name, f), which calls f(TaskType{}) for the named one. Library code
// goes through the run-time registry instead (miso/task_registry.hpp), which serves user tasks too.
#pragma once

#include <string>
#include <vector>

#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "kernels/tasks/reacher.hpp"
#include "kernels/tasks/toy.hpp"
#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

inline const std::vector<std::string>& builtin_task_names() {
  static const std::vector<std::string> names{"toy", "cartpole", "reacher", "driving"};
  return names;
}

//! Calls f(Task{}) for the built-in task called `name`; throws miso::Error naming the task otherwise.
template <class F>
decltype(auto) with_builtin_task(const std::string& name, F&& f) {
  if (name == ToyTask::kName) return f(ToyTask{});
  if (name == CartpoleTask::kName) return f(CartpoleTask{});
  if (name == ReacherTask::kName) return f(ReacherTask{});
  if (name == DrivingTask::kName) return f(DrivingTask{});
  throw Error("'" + name + "' is not a built-in task (expected toy, cartpole, reacher or driving)");
}

}  // namespace miso
