// Launcher-side API that g++ can read: no __global__ here.
#pragma once

namespace miso::cuda {

//! Number of CUDA devices visible to this process (0 when there is no driver or no GPU).
int visible_device_count();

}  // namespace miso::cuda
