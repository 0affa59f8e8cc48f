// The MISO step on the GPU behind miso::Planner (miso/planner.hpp) for an initializer that is a
// model's candidates: the features are built on the host (nn::network_input, the CPU path's own) and
// uploaded with the problems; on the device the fused forward (cuda/nn/fused_forward.h) writes the
// network's outputs, outputs_to_candidates turns them into physical controls where the solver reads
// them (behind the warm start for MISO*), and launch_solve (cuda/solvers/solve.h) refines and
// selects. Buffers are reused (grown with B), the device part of each batch size is captured once
// into a CUDA graph and replayed. CPU reference: the same Planner with Backend::Cpu
// (tests/cuda/planner_cuda_test.cpp). g++-readable: no __global__ here.
#pragma once

#include <vector>

#include "miso/planner.hpp"

namespace miso::cuda {

//! The step for one setup (model uploaded now). One plan at a time per object (it holds a lock).
DevicePlanStep make_device_plan_step(const DevicePlanSetup& setup);

//! nn::predict_candidates on the GPU: the same features, the fused forward, the candidates downloaded
//! (B, K, H, NU). Uploads the model at each call (`miso predict --backend cuda`; the planner keeps its own).
std::vector<float> predict_on_device(const nn::Model& model, const float* x0s, const float* refs, const float* ws_controls,
                                     const float* ws_states, int B);

//! Installs make_device_plan_step as the planner's CUDA step (miso::set_cuda_plan_step).
void register_planner_step();

}  // namespace miso::cuda
