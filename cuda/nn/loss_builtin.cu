// The GPU loss kernels of the built-in tasks (kernels/tasks/builtin_tasks.hpp; cuda/nn/loss_impl.cuh
// instantiated for each) and their registration. Tested in tests/cuda/loss_test.cpp.
#include "cuda/nn/loss_impl.cuh"
#include "kernels/tasks/builtin_tasks.hpp"

namespace miso::cuda::train {

void register_builtin_loss_kernels() {
  ::miso::BuiltinTasks::for_each([](auto task) { register_task_loss<decltype(task)>(); });
}

}  // namespace miso::cuda::train
