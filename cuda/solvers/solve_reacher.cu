// The CUDA solve kernels instantiated for the reacher task (one file per task keeps builds parallel).
#include "cuda/solvers/solve_impl.cuh"
#include "kernels/tasks/reacher.hpp"

namespace miso::cuda {
MISO_CUDA_INSTANTIATE_SOLVE_TASK(::miso::ReacherTask)
}  // namespace miso::cuda
