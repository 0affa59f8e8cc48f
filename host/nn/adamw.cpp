// AdamW and clipping; see adamw.hpp.
#include "host/nn/adamw.hpp"

#include <cmath>

namespace miso::nn {

AdamWState make_adamw_state(int64_t n) {
  AdamWState s;
  s.m.assign(static_cast<size_t>(n), 0.f);
  s.v.assign(static_cast<size_t>(n), 0.f);
  return s;
}

void adamw_step(const AdamWOptions& o, AdamWState& s, float* params, const float* grads, const std::vector<ParamSpec>& specs) {
  s.step += 1;
  const double bc1 = 1 - std::pow(o.beta1, static_cast<double>(s.step));
  const double bc2 = 1 - std::pow(o.beta2, static_cast<double>(s.step));
  const float decay = static_cast<float>(1 - o.lr * o.weight_decay);
  const float step_size = static_cast<float>(o.lr / bc1), bc2_sqrt = static_cast<float>(std::sqrt(bc2));
  const float b1 = static_cast<float>(o.beta1), b2 = static_cast<float>(o.beta2), eps = static_cast<float>(o.eps);
  for (const ParamSpec& p : specs) {
    if (!p.trainable) continue;
    for (int64_t i = p.offset; i < p.offset + p.size; ++i) {
      const float g = grads[i];
      params[i] *= decay;
      s.m[i] += (g - s.m[i]) * (1.f - b1);  // lerp, as torch
      s.v[i] = s.v[i] * b2 + (1.f - b2) * g * g;
      const float denom = std::sqrt(s.v[i]) / bc2_sqrt + eps;
      params[i] -= step_size * (s.m[i] / denom);
    }
  }
}

double clip_grad_norm(float* grads, int64_t n, double max_norm) {
  double ss = 0;
  for (int64_t i = 0; i < n; ++i) ss += static_cast<double>(grads[i]) * grads[i];
  const double norm = std::sqrt(ss);
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1) {
    const float c = static_cast<float>(coef);
    for (int64_t i = 0; i < n; ++i) grads[i] *= c;
  }
  return norm;
}

}  // namespace miso::nn
