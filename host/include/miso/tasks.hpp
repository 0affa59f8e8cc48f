// The built-in task types (kernels/tasks/) and, for code that wants all four at compile time (tests,
// benchmarks), with_builtin_task(name, f), which calls f(TaskType{}) for the named one. Library code
// goes through the run-time registry instead (miso/task_registry.hpp), which serves user tasks too.
#pragma once

#include <iterator>
#include <string>
#include <vector>

#include "kernels/tasks/builtin_tasks.hpp"
#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

//! The names of BuiltinTasks (kernels/tasks/builtin_tasks.hpp), in its order: toy, cartpole, reacher, driving.
inline const std::vector<std::string>& builtin_task_names() {
  static const std::vector<std::string> names(std::begin(BuiltinTasks::kNames), std::end(BuiltinTasks::kNames));
  return names;
}

namespace detail {
template <class F, class Task, class... Rest>
decltype(auto) with_task_of(TaskList<Task, Rest...>, const std::string& name, F& f) {
  if (name == Task::kName) return f(Task{});
  if constexpr (sizeof...(Rest) > 0) {
    return with_task_of(TaskList<Rest...>{}, name, f);
  } else {
    std::string expected;
    for (int i = 0; i < BuiltinTasks::kSize; ++i)
      expected += (i == 0 ? "" : i + 1 == BuiltinTasks::kSize ? " or " : ", ") + std::string(BuiltinTasks::kNames[i]);
    throw Error("'" + name + "' is not a built-in task (expected " + expected + ")");
  }
}
}  // namespace detail

//! Calls f(Task{}) for the built-in task called `name`; throws miso::Error naming the task otherwise.
template <class F>
decltype(auto) with_builtin_task(const std::string& name, F&& f) {
  return detail::with_task_of(BuiltinTasks{}, name, f);
}

}  // namespace miso
