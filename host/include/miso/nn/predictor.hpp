// Inference for the solve API: problem instances in, K candidate control sequences out, in physical
// units. Builds the network input exactly as reference.md §2.3: e_t = g_hat_t - x_hat^ws_t
// (separately standardized reference and warm-start states, t = 0..H-1) concatenated with the
// standardized warm-start controls; de-standardizes outputs with the input_trajectory scaler.
#pragma once

#include <vector>

#include "miso/nn/model.hpp"

namespace miso::nn {

//! x0s (B, nx) current states (used only for the cart-pole angle wrap, as the reference does at
//! inference); refs (B, H+1, nx) goal broadcast or reference trajectory; ws_controls (B, H, nu);
//! ws_states (B, H+1, nx). Returns (B, K, H, nu) with K = model.candidates(), float32, physical units.
//! packed: pack_model(model), for a model that predicts many times (the same values; nullptr: none).
std::vector<float> predict_candidates(const Model& model, const float* x0s, const float* refs, const float* ws_controls,
                                      const float* ws_states, int B, const PackedModel* packed = nullptr);

//! What predict_candidates feeds the network for these problems: the cart-pole angles wrapped first
//! where the task asks for it (TaskTraits::wrap_angle_features), then build_features. (B, H, src_dim).
std::vector<float> network_input(const Model& model, const float* x0s, const float* refs, const float* ws_controls,
                                 const float* ws_states, int B);

//! The standardized network input (B, H, nx + nu) for the same arguments (what predict feeds the net).
std::vector<float> build_features(const Model& model, const float* refs, const float* ws_controls, const float* ws_states, int B);

}  // namespace miso::nn
