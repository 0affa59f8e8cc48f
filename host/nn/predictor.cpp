// Inference from problem instances; see miso/nn/predictor.hpp.
#include "miso/nn/predictor.hpp"

#include <cmath>

#include "host/nn/scaler.hpp"
#include "kernels/common/math.hpp"
#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::nn {

std::vector<float> build_features(const Model& model, const float* refs, const float* ws_controls, const float* ws_states, int B) {
  std::vector<float> src(static_cast<size_t>(B) * model.config.src_len * model.config.src_dim);
  build_features(model.task, model.scalers, model.config, refs, ws_controls, ws_states, B, src.data());
  return src;
}

std::vector<float> network_input(const Model& model, const float* x0s, const float* refs, const float* ws_controls,
                                 const float* ws_states, int B) {
  (void)x0s;
  const TaskShape ts = task_shape(model.task);
  const int nx = ts.nx, H = ts.horizon;
  const TaskEntry& task = find_task(model.task);
  if (task.traits.wrap_angle_features) {
    // The cart-pole reference wraps theta of the goal and the warm-start states before predicting (§2.3).
    std::vector<float> r(refs, refs + static_cast<size_t>(B) * (H + 1) * nx), w(ws_states, ws_states + r.size());
    for (size_t i = 0; i < r.size(); ++i) {
      if (!task.is_angle[i % nx]) continue;
      r[i] = static_cast<float>(km::wrap_angle(static_cast<double>(r[i])));
      w[i] = static_cast<float>(km::wrap_angle(static_cast<double>(w[i])));
    }
    return build_features(model, r.data(), ws_controls, w.data(), B);
  }
  return build_features(model, refs, ws_controls, ws_states, B);
}

std::vector<float> predict_candidates(const Model& model, const float* x0s, const float* refs, const float* ws_controls,
                                      const float* ws_states, int B, const PackedModel* packed) {
  MISO_CHECK(B >= 0, "predict_candidates: negative batch");
  MISO_CHECK(!model.members.empty(), "predict_candidates: the model has no weights");
  const TaskShape ts = task_shape(model.task);
  const int nu = ts.nu, H = ts.horizon, K = model.candidates();
  const std::vector<float> src = network_input(model, x0s, refs, ws_controls, ws_states, B);
  std::vector<float> y(static_cast<size_t>(B) * H * K * nu);
  model_forward(model, src.data(), B, y.data(), packed);
  // (B, H, K, nu) standardized -> (B, K, H, nu) physical
  std::vector<float> out(y.size());
  for (int b = 0; b < B; ++b)
    for (int t = 0; t < H; ++t)
      for (int k = 0; k < K; ++k)
        for (int d = 0; d < nu; ++d)
          out[((static_cast<size_t>(b) * K + k) * H + t) * nu + d] = static_cast<float>(
              destandardize(model.scalers.input_trajectory, y[((static_cast<size_t>(b) * H + t) * K + k) * nu + d], d));
  return out;
}

}  // namespace miso::nn
