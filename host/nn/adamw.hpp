// AdamW with decoupled weight decay (torch.optim.AdamW's arithmetic) and global gradient-norm
// clipping (torch.nn.utils.clip_grad_norm_). Parameters without gradient (ln_f) are skipped.
#pragma once

#include <cstdint>
#include <vector>

#include "host/nn/transformer.hpp"

namespace miso::nn {

struct AdamWOptions {
  double lr = 3e-4, beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 1e-4;
};

struct AdamWState {
  std::vector<float> m, v;  //!< (param_count) first and second moments
  int64_t step = 0;
};

AdamWState make_adamw_state(int64_t n);

//! One step: p *= 1 - lr wd; m, v updated; p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps),
//! for the trainable tensors of `specs` only.
void adamw_step(const AdamWOptions& o, AdamWState& s, float* params, const float* grads, const std::vector<ParamSpec>& specs);

//! Scales grads (n) by max_norm / (norm + 1e-6) when that is < 1; returns the global L2 norm before.
double clip_grad_norm(float* grads, int64_t n, double max_norm);

}  // namespace miso::nn
