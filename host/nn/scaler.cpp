// Standardization and network features; see scaler.hpp.
#include "host/nn/scaler.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::nn {

Scaler fit_scaler(const float* x, int64_t rows, int D) {
  Scaler s;
  s.mean.assign(D, 0.0);
  s.scale.assign(D, 1.0);
  if (rows == 0) return s;
  for (int64_t r = 0; r < rows; ++r)
    for (int i = 0; i < D; ++i) s.mean[i] += x[r * D + i];
  for (int i = 0; i < D; ++i) s.mean[i] /= static_cast<double>(rows);
  std::vector<double> var(D, 0.0);
  for (int64_t r = 0; r < rows; ++r)
    for (int i = 0; i < D; ++i) { const double e = x[r * D + i] - s.mean[i]; var[i] += e * e; }
  for (int i = 0; i < D; ++i) {
    const double sd = std::sqrt(var[i] / static_cast<double>(rows));
    // sklearn: a (numerically) constant feature keeps scale 1
    s.scale[i] = (sd == 0 || sd < 10 * DBL_EPSILON * std::fabs(s.mean[i])) ? 1.0 : sd;
  }
  return s;
}

Scalers fit_scalers(const io::Dataset& d, const std::vector<int64_t>& idx) {
  const io::Dataset sub = io::dataset_subset(d, idx);
  const int64_t n = sub.n, H = d.H;
  Scalers s;
  s.current_state = fit_scaler(sub.current_state.data(), n, d.nx);
  s.reference = fit_scaler(sub.reference.data(), n * (H + 1), d.nx);
  s.input_trajectory = fit_scaler(sub.input_trajectory.data(), n * H, d.nu);
  s.state_trajectory = fit_scaler(sub.state_trajectory.data(), n * (H + 1), d.nx);
  s.warm_start_input_trajectory = fit_scaler(sub.warm_start_input_trajectory.data(), n * H, d.nu);
  s.warm_start_state_trajectory = fit_scaler(sub.warm_start_state_trajectory.data(), n * (H + 1), d.nx);
  return s;
}

void build_features(const std::string& task, const Scalers& s, const TransformerConfig& cfg, const float* refs, const float* ws_u,
                    const float* ws_x, int B, float* src) {
  const TaskShape ts = task_shape(task);
  const int nx = ts.nx, nu = ts.nu, H = ts.horizon;
  MISO_CHECK(cfg.src_len == H, "build_features: model src_len ", cfg.src_len, " != task horizon ", H);
  if (find_task(task).traits.toy_network) {  // §10: the input is zeros
    std::fill(src, src + static_cast<size_t>(B) * H * cfg.src_dim, 0.f);
    return;
  }
  MISO_CHECK(cfg.src_dim == nx + nu, "build_features: model src_dim ", cfg.src_dim, " != nx + nu = ", nx + nu);
  for (int b = 0; b < B; ++b)
    for (int t = 0; t < H; ++t) {
      float* o = src + (static_cast<size_t>(b) * H + t) * (nx + nu);
      const float* g = refs + (static_cast<size_t>(b) * (H + 1) + t) * nx;
      const float* xw = ws_x + (static_cast<size_t>(b) * (H + 1) + t) * nx;
      const float* uw = ws_u + (static_cast<size_t>(b) * H + t) * nu;
      for (int i = 0; i < nx; ++i)
        o[i] = static_cast<float>(standardize(s.reference, g[i], i) - standardize(s.warm_start_state_trajectory, xw[i], i));
      for (int j = 0; j < nu; ++j) o[nx + j] = static_cast<float>(standardize(s.warm_start_input_trajectory, uw[j], j));
    }
}

}  // namespace miso::nn
