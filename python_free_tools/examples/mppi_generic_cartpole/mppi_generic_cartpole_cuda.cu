// The example task on the GPU: nvcc instantiates miso's solver kernels for mppi_generic::CartpoleTask
// here (built only where miso has its CUDA backend; register_cartpole_task() calls this).
#include "cuda/register_task.cuh"
#include "mppi_generic_cartpole_task.hpp"

namespace mppi_generic {

void register_cartpole_cuda() { miso::cuda::register_task<CartpoleTask>(); }

}  // namespace mppi_generic
