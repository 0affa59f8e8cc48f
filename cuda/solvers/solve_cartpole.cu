// The CUDA solve kernels instantiated for the cartpole task (one file per task keeps builds parallel).
#include "cuda/solvers/solve_impl.cuh"
#include "kernels/tasks/cartpole.hpp"

namespace miso::cuda {
MISO_CUDA_INSTANTIATE_SOLVE_TASK(::miso::CartpoleTask)
}  // namespace miso::cuda
