// Built-in tasks by name. with_task(name, f) calls f(TaskType{}) for the named task, so host code
// written once as a template over the Task concept (kernels/tasks/task_concept.hpp) serves them all.
#pragma once

#include <string>
#include <vector>

#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "kernels/tasks/reacher.hpp"
#include "kernels/tasks/toy.hpp"
#include "miso/error.hpp"

namespace miso {

inline const std::vector<std::string>& builtin_task_names() {
  static const std::vector<std::string> names{"toy", "cartpole", "reacher", "driving"};
  return names;
}

//! Calls f(Task{}) for the task called `name`; throws miso::Error naming the task otherwise.
template <class F>
decltype(auto) with_task(const std::string& name, F&& f) {
  if (name == ToyTask::kName) return f(ToyTask{});
  if (name == CartpoleTask::kName) return f(CartpoleTask{});
  if (name == ReacherTask::kName) return f(ReacherTask{});
  if (name == DrivingTask::kName) return f(DrivingTask{});
  throw Error("unknown task '" + name + "' (expected toy, cartpole, reacher or driving)");
}

//! Sizes of a task without instantiating anything else.
struct TaskShape {
  int nx = 0, nu = 0, horizon = 0;  //!< horizon H: H controls, H+1 states
};
inline TaskShape task_shape(const std::string& name) {
  return with_task(name, [](auto t) { using T = decltype(t); return TaskShape{T::NX, T::NU, T::H}; });
}

}  // namespace miso
