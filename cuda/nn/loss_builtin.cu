// The GPU loss kernels of the four built-in tasks (cuda/nn/loss_impl.cuh instantiated for each) and
// their registration. Tested in tests/cuda/loss_test.cpp.
#include "cuda/nn/loss_impl.cuh"
#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "kernels/tasks/reacher.hpp"
#include "kernels/tasks/toy.hpp"

namespace miso::cuda::train {

void register_builtin_loss_kernels() {
  register_task_loss<::miso::ToyTask>();
  register_task_loss<::miso::CartpoleTask>();
  register_task_loss<::miso::ReacherTask>();
  register_task_loss<::miso::DrivingTask>();
}

}  // namespace miso::cuda::train
