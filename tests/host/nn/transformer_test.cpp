// The whole Transformer: reference fixtures (PyTorch weights and outputs), a hand-computed tiny
// model, and the network gradient against central differences in double.
#include "host/nn/transformer.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "host/io/safetensors.hpp"
#include "host/nn/model_file.hpp"
#include "common/allclose.hpp"
#include "common/fixtures.hpp"
#include "host/nn/gradcheck.hpp"

namespace miso::nn {
namespace {

using test::Tol;

class Fixture : public ::testing::TestWithParam<std::string> {};

TEST_P(Fixture, MatchesTheReferenceOutputInDoubleAndFloat) {
  const std::string task = GetParam();
  const Model model = load_model(test::fixture_path("transformer_" + task + "_K4.safetensors"));
  EXPECT_EQ(model.config.K, 4);
  EXPECT_EQ(model.config.n_layer, 4);
  const auto io = io::read_safetensors(test::fixture_path("transformer_" + task + "_K4_io.safetensors"));
  const auto& in_t = io.get("input");
  const int B = static_cast<int>(in_t.shape[0]);
  ASSERT_EQ(in_t.shape[1], model.config.src_len);
  ASSERT_EQ(in_t.shape[2], model.config.src_dim);
  const auto expected = io.f32("output", {B, model.config.src_len, 4, model.config.out_dim});
  const auto input = io.f32("input");

  // double arithmetic on the float32 weights, as the fixture was made
  const std::vector<double> pd(model.members[0].begin(), model.members[0].end());
  const std::vector<double> xd(input.begin(), input.end());
  std::vector<double> yd(expected.size());
  TransformerContext<double> cd;
  transformer_forward(model.config, pd.data(), xd.data(), B, yd.data(), cd);
  EXPECT_ALLCLOSE(yd, expected, (Tol{1e-7, 1e-5}));
  double worst = 0;
  for (size_t i = 0; i < yd.size(); ++i) worst = std::max(worst, std::fabs(yd[i] - expected[i]) / std::max(1e-3, std::fabs(double(expected[i]))));
  RecordProperty("max_rel_error_double", std::to_string(worst));
  std::printf("[fixture %s] double: max rel error %.3g\n", task.c_str(), worst);

  std::vector<float> yf(expected.size());
  model_forward(model, input.data(), B, yf.data());
  EXPECT_ALLCLOSE(yf, expected, (Tol{1e-5, 1e-3}));
  worst = 0;
  for (size_t i = 0; i < yf.size(); ++i) worst = std::max(worst, std::fabs(double(yf[i]) - expected[i]) / std::max(1e-3, std::fabs(double(expected[i]))));
  std::printf("[fixture %s] float: max rel error %.3g\n", task.c_str(), worst);
}
INSTANTIATE_TEST_SUITE_P(Tasks, Fixture, ::testing::Values("driving", "cartpole"));

TEST(Transformer, ParameterCountsMatchTheReference) {
  // reference.md §1: driving K=32 204,416 (incl. ln_f); K=1 200,386; K=16 202,336; cart-pole K=32 200,224; reacher K=32 202,560.
  EXPECT_EQ(param_count(default_config("driving", 32)), 204416);
  EXPECT_EQ(param_count(default_config("driving", 1)), 200386);
  EXPECT_EQ(param_count(default_config("driving", 16)), 202336);
  EXPECT_EQ(param_count(default_config("cartpole", 32)), 200224);
  EXPECT_EQ(param_count(default_config("reacher", 32)), 202560);
}

// A 1-layer, 1-head, width-2 model with T = 2 tokens, src_dim 1, out_dim 1, K = 1, whose output is
// derived by hand (no matrices):
//   enc_w = [1, -1]^T, enc_b = 0, pos = [[0, 0], [sqrt2, sqrt2]] (scaled by 2^-1/2 -> adds (1, 1) to token 1)
//   inputs s = (1, 2)  =>  x0_0 = (1, -1), x0_1 = (2, -2) + (1, 1) = (3, -1)
//   LN1 (w = 1, eps = 1e-5): x0_0 has mean 0, var 1 -> (1, -1) r,  r = 1/sqrt(1 + 1e-5)
//                            x0_1 has mean 1, var 4 -> (1, -1) r', r' = 2/sqrt(4 + 1e-5)
//   q = k = 0 (zero rows of c_attn) => uniform attention 1/2; v = LN1 output (identity rows); proj = identity
//   => both tokens get (m, -m), m = (r + r')/2:  res1_0 = (1 + m, -1 - m), res1_1 = (3 + m, -1 - m)
//   LN2: res1_0 -> (1, -1) a0, a0 = (1+m)/sqrt((1+m)^2 + 1e-5); res1_1 (mean 1) -> (1, -1) a1, a1 = (2+m)/sqrt((2+m)^2 + 1e-5)
//   c_fc row 0 = (1, 0), other rows 0 => hidden unit 0 = a_t, GELU(a) = a/2 (1 + erf(a/sqrt2)); c_proj column 0 = (1, 1)
//   => res2_t = res1_t + GELU(a_t) (1, 1)
//   dec w = (1, 1), b = 0.5: y_t = sum(res1_t) + 2 GELU(a_t) + 0.5  =>  y_0 = 2 GELU(a0) + 0.5, y_1 = 2.5 + 2 GELU(a1)
// Numerically (evaluated separately): y_0 = 2.182686783845..., y_1 = 4.182688288452...
TEST(Transformer, TinyModelGivesTheHandDerivedOutput) {
  TransformerConfig c;
  c.n_layer = 1; c.n_head = 1; c.n_embd = 2; c.dropout = 0; c.src_dim = 1; c.src_len = 2; c.out_dim = 1; c.K = 1;
  std::vector<double> p(param_count(c), 0.0);
  auto W = carve_tensors<double*>(c, p.data());
  W.enc_w[0] = 1; W.enc_w[1] = -1;
  W.pos[2] = std::sqrt(2.0); W.pos[3] = std::sqrt(2.0);
  auto& L = W.layers[0];
  L.ln1_w[0] = L.ln1_w[1] = 1;
  L.qkv_w[4 * 2 + 0] = 1; L.qkv_w[5 * 2 + 1] = 1;  // v rows (rows 4, 5 of the 6x2 c_attn) = identity
  L.proj_w[0] = 1; L.proj_w[3] = 1;
  L.ln2_w[0] = L.ln2_w[1] = 1;
  L.fc_w[0] = 1;                                   // c_fc (8x2) row 0 = (1, 0)
  L.mlp_w[0 * 8 + 0] = 1; L.mlp_w[1 * 8 + 0] = 1;  // c_proj (2x8) column 0 = (1, 1)
  W.lnf_w[0] = W.lnf_w[1] = 1;
  W.dec_w[0] = W.dec_w[1] = 1; W.dec_b[0] = 0.5;

  const double r = 1 / std::sqrt(1 + 1e-5), rp = 2 / std::sqrt(4 + 1e-5), m = (r + rp) / 2;
  const double a0 = (1 + m) / std::sqrt((1 + m) * (1 + m) + 1e-5), a1 = (2 + m) / std::sqrt((2 + m) * (2 + m) + 1e-5);
  auto gelu = [](double a) { return 0.5 * a * (1 + std::erf(a / std::sqrt(2.0))); };
  const std::vector<double> expected = {2 * gelu(a0) + 0.5, 2.5 + 2 * gelu(a1)};
  EXPECT_NEAR(expected[0], 2.182686783845, 1e-11);
  EXPECT_NEAR(expected[1], 4.182688288452, 1e-11);

  const std::vector<double> s = {1, 2};
  std::vector<double> y(2);
  TransformerContext<double> ctx;
  transformer_forward(c, p.data(), s.data(), 1, y.data(), ctx);
  EXPECT_ALLCLOSE(y, expected, (Tol{1e-14, 1e-14}));
}

struct GradCase {
  bool dropout, tanh;
};
class NetworkGrad : public ::testing::TestWithParam<GradCase> {};

TEST_P(NetworkGrad, BackwardMatchesCentralDifferences) {
  const GradCase gc = GetParam();
  TransformerConfig c;
  c.n_layer = 2; c.n_head = 2; c.n_embd = 8; c.dropout = gc.dropout ? 0.2 : 0.0; c.src_dim = 3; c.src_len = 4;
  c.out_dim = 2; c.K = 3; c.output_tanh = gc.tanh;
  const int B = 2;
  std::vector<double> p(param_count(c));
  init_params(c, p.data(), 7);
  std::mt19937_64 rng(9);
  for (auto& v : p) v += std::uniform_real_distribution<double>(-0.2, 0.2)(rng);  // off the init (LN weights != 1)
  auto src = test::random_vec(static_cast<size_t>(B) * c.src_len * c.src_dim, rng);
  auto dout = test::random_vec(static_cast<size_t>(B) * c.src_len * c.K * c.out_dim, rng);
  const DropoutRng drop{123, 4};
  std::vector<double> y(dout.size());
  TransformerContext<double> ctx;
  auto f = [&]() {
    transformer_forward(c, p.data(), src.data(), B, y.data(), ctx, gc.dropout ? &drop : nullptr);
    double s = 0;
    for (size_t i = 0; i < y.size(); ++i) s += y[i] * dout[i];
    return s;
  };
  f();
  std::vector<double> g(p.size(), 5.0), dsrc(src.size(), 0.0);
  transformer_backward(c, p.data(), ctx, dout.data(), g.data(), GradientMode::Overwrite, dsrc.data());
  const auto ng = test::numeric_gradient(f, p);
  const auto nsrc = test::numeric_gradient(f, src);
  const double e_p = test::max_rel_error(g, ng), e_s = test::max_rel_error(dsrc, nsrc);
  std::printf("[network grad dropout=%d tanh=%d] params: max rel error %.3g, input: %.3g\n", gc.dropout, gc.tanh, e_p, e_s);
  EXPECT_LE(e_p, 1e-6);
  EXPECT_LE(e_s, 1e-6);
  // Entry by entry (relative to max(|n|, 1e-3)) the finite-difference noise is ~1e-9 absolute.
  EXPECT_LE(test::max_entry_rel_error(g, ng), 1e-5);
  // ln_f has no gradient.
  const auto lnf = carve_tensors<double*>(c, g.data()).lnf_w;
  for (int i = 0; i < c.n_embd; ++i) EXPECT_EQ(lnf[i], 0.0);
}
INSTANTIATE_TEST_SUITE_P(Modes, NetworkGrad,
                         ::testing::Values(GradCase{false, false}, GradCase{true, false}, GradCase{false, true}));

TEST(Transformer, EvalModeIgnoresDropoutAndTrainingModeUsesIt) {
  TransformerConfig c = default_config("cartpole", 2);
  std::vector<float> p(param_count(c));
  init_params(c, p.data(), 1);
  std::vector<float> src(static_cast<size_t>(3) * c.src_len * c.src_dim, 0.3f), y1(3 * c.src_len * 2), y2(y1.size()), y3(y1.size());
  TransformerContext<float> ctx;
  transformer_forward(c, p.data(), src.data(), 3, y1.data(), ctx);
  transformer_forward(c, p.data(), src.data(), 3, y2.data(), ctx);
  EXPECT_EQ(y1, y2);
  const DropoutRng d{1, 0};
  transformer_forward(c, p.data(), src.data(), 3, y3.data(), ctx, &d);
  EXPECT_NE(y1, y3);
}

}  // namespace
}  // namespace miso::nn
