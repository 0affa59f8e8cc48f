// GPU support for a task outside the built-ins: include this in a .cu file compiled by nvcc and call
// miso::cuda::register_task<Task>() after miso::register_task<Task>(...) (miso/register_task.hpp).
// It instantiates the solver kernels (box-DDP, MPPI, iLQR, both kernel versions, float and double)
// and the training loss kernels for Task, and makes miso::solve(..., Backend::Cuda), `--backend cuda`
// and `miso train --backend cuda` accept the task's name.
// Every member of Task must be MISO_HD and free of host-only calls.
#pragma once

#include "cuda/nn/loss_impl.cuh"
#include "cuda/solvers/solve_impl.cuh"

namespace miso::cuda {

template <class Task>
void register_task() {
  register_task_kernels(Task::kName, &launch_solve_task<Task, float>, &launch_solve_task<Task, double>);
  train::register_task_loss<Task>();
}

}  // namespace miso::cuda
