// The built-in tasks, listed once. Everything that needs all of them expands BuiltinTasks: the host
// registry (host/tasks/builtin_tasks.cpp), miso::builtin_task_names and with_builtin_task
// (miso/tasks.hpp), the CUDA solver and loss kernel tables (cuda/solvers/solve.cu,
// cuda/nn/loss_builtin.cu). Adding a built-in task is one entry here plus its traits and sampler in
// host/tasks/builtin_tasks.cpp (a missing one does not compile). The order is the registry's order.
#pragma once

#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "kernels/tasks/reacher.hpp"
#include "kernels/tasks/toy.hpp"

namespace miso {

//! A compile-time list of task types (see kernels/tasks/task_concept.hpp).
template <class... Tasks>
struct TaskList {
  static constexpr int kSize = sizeof...(Tasks);
  static constexpr const char* kNames[] = {Tasks::kName...};
  //! Calls f(Task{}) for every task, in list order.
  template <class F>
  static void for_each(F&& f) {
    (f(Tasks{}), ...);
  }
};

using BuiltinTasks = TaskList<ToyTask, CartpoleTask, ReacherTask, DrivingTask>;

}  // namespace miso
