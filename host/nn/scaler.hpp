// Feature standardization (reference.md §2.2) and the network input of §2.3. The six scalers are
// fitted on the training split and stored with the model (miso/nn/model.hpp Scalers).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/io/dataset.hpp"
#include "miso/nn/model.hpp"

namespace miso::nn {

//! sklearn StandardScaler over `rows` rows of D features (float64 sums, ddof 0, constant -> scale 1).
Scaler fit_scaler(const float* x /*(rows, D)*/, int64_t rows, int D);
//! The six scalers over the instances idx of d (all rows of each field).
Scalers fit_scalers(const io::Dataset& d, const std::vector<int64_t>& idx);

//! (x - mean) / scale for feature i of D, or x for an empty (identity) scaler.
inline double standardize(const Scaler& s, double x, int i) { return s.mean.empty() ? x : (x - s.mean[i]) / s.scale[i]; }
inline double destandardize(const Scaler& s, double y, int i) { return s.mean.empty() ? y : y * s.scale[i] + s.mean[i]; }

//! src (B, H, src_dim): e_t = std_ref(ref_t) - std_wsx(ws_x_t), t < H, then std_wsu(ws_u_t).
//! refs (B, H+1, nx), ws_u (B, H, nu), ws_x (B, H+1, nx). The toy task (§10) feeds zeros (src_dim 1).
void build_features(const std::string& task, const Scalers& s, const TransformerConfig& cfg, const float* refs, const float* ws_u,
                    const float* ws_x, int B, float* src);

}  // namespace miso::nn
