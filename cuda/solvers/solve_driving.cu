// The CUDA solve kernels instantiated for the driving task (one file per task keeps builds parallel).
#include "cuda/solvers/solve_impl.cuh"
#include "kernels/tasks/driving.hpp"

namespace miso::cuda {
MISO_CUDA_INSTANTIATE_SOLVE_TASK(::miso::DrivingTask)
}  // namespace miso::cuda
