// The MISO training losses on the GPU (the device twin of host/nn/losses_task.hpp: control, state
// through the task's dynamics and its adjoint, pairwise distance with the tanh soft clip; none / pd /
// wta / mix), fused with the de-standardization of the network outputs, so the trainer's whole step
// stays on the device. Kernels are instantiated per task (cuda/nn/loss_impl.cuh) and found by task
// name; built-ins are registered by register_builtin_loss_kernels() (called by register_backend()),
// other tasks by miso::cuda::register_task<Task>() (cuda/register_task.cuh).
// Tested against the CPU loss in tests/cuda/loss_test.cpp. g++-readable: no __global__ here.
#pragma once

#include <cuda_runtime_api.h>

#include <string>

#include "cuda/common/buffer.h"
#include "miso/nn/model.hpp"

namespace miso::cuda::train {

//! Per-(b, k) scratch of the loss, grown on demand and reused (no allocation once sized).
struct LossWorkspace {
  DeviceBuffer<double> per_candidate;  //!< (4, B*K) rows L_ctrl, L_state, L_pd, coefficient in the total
  DeviceBuffer<float> grad_parts;      //!< (B, K, T, NU) d L_state / d u per candidate, then (B, T, K, NU) u
};

//! The loss of standardized outputs y (B, T, K, NU) (device) against the oracle u_star (B, T, NU)
//! and x_star (B, T+1, NX) (device, physical units), with u = y * u_scale + u_mean per control
//! (computed in double and rounded to float, as the CPU trainer's to_physical; u_mean/u_scale (NU)
//! device doubles, both nullptr = identity). Writes terms (device, 4 doubles): total, ctrl, state, pd,
//! reduced exactly as nn::miso_loss (mean over (b, k) for none / pd, the selected head for wta / mix).
//! dy (B, T, K, NU) device, unless nullptr: d total / d y, computed as the CPU trainer does:
//! (d total / d u * float(u_scale)) * grad_scale. Throws miso::Error for a task without registered
//! loss kernels, B < 1 or K < 1. Asynchronous on s.
void miso_loss(const std::string& task, nn::LossKind kind, const nn::LossWeights& w, const float* y, const double* u_mean,
               const double* u_scale, const float* u_star, const float* x_star, int B, int K, float* dy, float grad_scale,
               double* terms, LossWorkspace& ws, cudaStream_t s);

//! Host signature of one task's loss launcher (what cuda/nn/loss_impl.cuh instantiates).
using LaunchLossFn = void (*)(nn::LossKind, const nn::LossWeights&, const float* y, const double* u_mean, const double* u_scale,
                              const float* u_star, const float* x_star, int B, int K, float* dy, float grad_scale, double* terms,
                              LossWorkspace& ws, cudaStream_t s);
void register_loss_kernels(const std::string& task, LaunchLossFn fn);
bool has_loss_kernels(const std::string& task);
//! The task's launcher (for callers that run many losses of one task); throws miso::Error naming the
//! task and how to register it when there is none. miso_loss is this plus the call.
LaunchLossFn loss_kernels(const std::string& task);
//! Registers the loss kernels of the built-in tasks (BuiltinTasks, kernels/tasks/builtin_tasks.hpp).
void register_builtin_loss_kernels();

}  // namespace miso::cuda::train
