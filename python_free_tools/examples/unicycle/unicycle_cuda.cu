// The example task on the GPU: nvcc instantiates miso's solver kernels for UnicycleTask here
// (built only where miso has its CUDA backend; register_unicycle_task() calls this).
#include "cuda/register_task.cuh"
#include "unicycle_task.hpp"

namespace unicycle {

void register_unicycle_cuda() { miso::cuda::register_task<UnicycleTask>(); }

}  // namespace unicycle
