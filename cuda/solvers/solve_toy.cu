// The CUDA solve kernels instantiated for the toy task (one file per task keeps builds parallel).
#include "cuda/solvers/solve_impl.cuh"
#include "kernels/tasks/toy.hpp"

namespace miso::cuda {
MISO_CUDA_INSTANTIATE_SOLVE_TASK(::miso::ToyTask)
}  // namespace miso::cuda
