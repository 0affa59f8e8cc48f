// `miso train --backend cuda`: the GPU engine of the trainer (cuda/nn/train_device.cu). g++-readable.
#pragma once

namespace miso::cuda::train {

//! Installs the GPU training engine behind nn::TrainOptions::backend == Backend::Cuda
//! (nn::set_cuda_train_engine); register_backend() calls it.
void register_train_engine();

}  // namespace miso::cuda::train
