// Inference: the network input follows reference.md §2.3 exactly, outputs come back de-standardized
// in (B, K, H, NU) order, and an ensemble concatenates its members along K.
#include "miso/nn/predictor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/allclose.hpp"
#include "kernels/common/math.hpp"

namespace miso::nn {
namespace {

using test::Tol;

Scalers some_scalers(int nx, int nu) {
  Scalers s;
  auto mk = [](int n, double m0, double s0) {
    Scaler c;
    for (int i = 0; i < n; ++i) { c.mean.push_back(m0 + 0.1 * i); c.scale.push_back(s0 + 0.5 * i); }
    return c;
  };
  s.current_state = mk(nx, 0, 1);
  s.reference = mk(nx, 0.3, 2);
  s.state_trajectory = mk(nx, 0, 1);
  s.warm_start_state_trajectory = mk(nx, -0.2, 1.5);
  s.warm_start_input_trajectory = mk(nu, 0.05, 0.7);
  s.input_trajectory = mk(nu, -0.4, 3);
  return s;
}

TEST(Predictor, FeaturesAreDifferencesOfSeparatelyStandardizedStatesThenControls) {
  Model m = make_model("driving", default_config("driving", 2), ModelKind::Transformer, 1, 0);
  m.scalers = some_scalers(5, 2);
  const int B = 2, H = 40, NX = 5, NU = 2;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> U(-3, 3);
  std::vector<float> ref(B * (H + 1) * NX), wsu(B * H * NU), wsx(B * (H + 1) * NX);
  for (auto* v : {&ref, &wsu, &wsx}) for (auto& x : *v) x = U(rng);
  const auto src = build_features(m, ref.data(), wsu.data(), wsx.data(), B);
  ASSERT_EQ(src.size(), static_cast<size_t>(B) * H * (NX + NU));
  const Scalers& s = m.scalers;
  for (int b = 0; b < B; ++b)
    for (int t = 0; t < H; ++t) {
      const float* o = &src[(b * H + t) * 7];
      for (int i = 0; i < NX; ++i) {
        const double g = (ref[(b * (H + 1) + t) * NX + i] - s.reference.mean[i]) / s.reference.scale[i];
        const double x = (wsx[(b * (H + 1) + t) * NX + i] - s.warm_start_state_trajectory.mean[i]) / s.warm_start_state_trajectory.scale[i];
        EXPECT_NEAR(o[i], g - x, 1e-6);
      }
      for (int j = 0; j < NU; ++j)
        EXPECT_NEAR(o[NX + j], (wsu[(b * H + t) * NU + j] - s.warm_start_input_trajectory.mean[j]) / s.warm_start_input_trajectory.scale[j], 1e-6);
    }
}

TEST(Predictor, OutputsAreDestandardizedCandidatesInBKHOrder) {
  for (ModelKind kind : {ModelKind::Transformer, ModelKind::Ensemble}) {
    const int members = kind == ModelKind::Ensemble ? 3 : 1;
    Model m = make_model("reacher", default_config("reacher", kind == ModelKind::Ensemble ? 1 : 3), kind, members, 5);
    m.scalers = some_scalers(6, 2);
    const int B = 2, H = 10, NX = 6, NU = 2, K = 3;
    std::vector<float> x0(B * NX, 0.f), ref(B * (H + 1) * NX, 0.2f), wsu(B * H * NU, -0.1f), wsx(B * (H + 1) * NX, 0.4f);
    ref[7] = 1.f;
    const auto cand = predict_candidates(m, x0.data(), ref.data(), wsu.data(), wsx.data(), B);
    ASSERT_EQ(cand.size(), static_cast<size_t>(B) * K * H * NU);
    const auto src = build_features(m, ref.data(), wsu.data(), wsx.data(), B);
    std::vector<float> y(static_cast<size_t>(B) * H * K * NU);
    model_forward(m, src.data(), B, y.data());
    std::vector<double> expect(cand.size());
    for (int b = 0; b < B; ++b)
      for (int k = 0; k < K; ++k)
        for (int t = 0; t < H; ++t)
          for (int d = 0; d < NU; ++d)
            expect[((b * K + k) * H + t) * NU + d] =
                y[((b * H + t) * K + k) * NU + d] * m.scalers.input_trajectory.scale[d] + m.scalers.input_trajectory.mean[d];
    EXPECT_ALLCLOSE(cand, expect, (Tol{1e-6, 1e-6}));
    if (kind == ModelKind::Ensemble) {
      // candidate k of the ensemble is member k alone
      Model one = m;
      one.kind = ModelKind::Transformer;
      one.members = {m.members[1]};
      const auto c1 = predict_candidates(one, x0.data(), ref.data(), wsu.data(), wsx.data(), B);
      for (int b = 0; b < B; ++b)
        for (int i = 0; i < H * NU; ++i) EXPECT_EQ(c1[b * H * NU + i], cand[(b * K + 1) * H * NU + i]);
    }
  }
}

TEST(Predictor, CartpoleWrapsThetaBeforePredicting) {
  Model m = make_model("cartpole", default_config("cartpole", 2), ModelKind::Transformer, 1, 1);
  const int H = 9, NX = 4;
  std::vector<float> x0(NX, 0.f), ref((H + 1) * NX, 0.f), wsu(H, 0.f), wsx((H + 1) * NX, 0.f), ref2, wsx2;
  for (int t = 0; t <= H; ++t) { ref[t * NX + 2] = 0.5f; wsx[t * NX + 2] = -0.3f; }
  ref2 = ref;
  wsx2 = wsx;
  for (int t = 0; t <= H; ++t) { ref2[t * NX + 2] += static_cast<float>(2 * km::kPi); wsx2[t * NX + 2] -= static_cast<float>(2 * km::kPi); }
  const auto a = predict_candidates(m, x0.data(), ref.data(), wsu.data(), wsx.data(), 1);
  const auto b = predict_candidates(m, x0.data(), ref2.data(), wsu.data(), wsx2.data(), 1);
  EXPECT_ALLCLOSE(b, a, (Tol{1e-5, 1e-5}));
}

}  // namespace
}  // namespace miso::nn
