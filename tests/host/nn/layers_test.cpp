// Every layer's backward against central differences of sum(dout * forward(x)) in double.
#include "host/nn/layers.hpp"

#include <gtest/gtest.h>

#include <cstring>

#include "miso/error.hpp"

#include "host/nn/gradcheck.hpp"

namespace miso::nn {
namespace {

using test::max_rel_error;
using test::numeric_gradient;
using test::random_vec;
constexpr double kTol = 1e-6;

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

TEST(Layers, LinearBackwardMatchesCentralDifferences) {
  std::mt19937_64 rng(1);
  const int N = 5, IC = 4, OC = 3;
  auto x = random_vec(N * IC, rng), w = random_vec(OC * IC, rng), b = random_vec(OC, rng), dout = random_vec(N * OC, rng);
  std::vector<double> y(N * OC);
  auto f = [&]() { linear_forward(y.data(), x.data(), w.data(), b.data(), N, IC, OC); return dot(y, dout); };
  std::vector<double> dx(N * IC, 0.0), dw(OC * IC, 7.0), db(OC, 7.0);
  f();
  linear_backward(dx.data(), dw.data(), db.data(), dout.data(), x.data(), w.data(), N, IC, OC, GradientMode::Overwrite);
  EXPECT_LE(max_rel_error(dx, numeric_gradient(f, x)), kTol);
  EXPECT_LE(max_rel_error(dw, numeric_gradient(f, w)), kTol);
  EXPECT_LE(max_rel_error(db, numeric_gradient(f, b)), kTol);
  // Accumulate adds; Ignore leaves the parameter gradients alone.
  auto dw2 = dw;
  std::vector<double> dx2(N * IC, 0.0);
  linear_backward(dx2.data(), dw2.data(), db.data(), dout.data(), x.data(), w.data(), N, IC, OC, GradientMode::Accumulate);
  for (size_t i = 0; i < dw.size(); ++i) EXPECT_DOUBLE_EQ(dw2[i], 2 * dw[i]);
  auto dw3 = dw;
  linear_backward(dx2.data(), dw3.data(), db.data(), dout.data(), x.data(), w.data(), N, IC, OC, GradientMode::Ignore);
  EXPECT_EQ(dw3, dw);
}

TEST(Layers, LayernormBackwardMatchesCentralDifferences) {
  std::mt19937_64 rng(2);
  const int N = 4, C = 6;
  auto x = random_vec(N * C, rng, -2, 2), w = random_vec(C, rng), dout = random_vec(N * C, rng);
  std::vector<double> y(N * C), mean(N), rstd(N);
  auto f = [&]() { layernorm_forward(y.data(), mean.data(), rstd.data(), x.data(), w.data(), N, C); return dot(y, dout); };
  f();
  std::vector<double> dx(N * C, 0.0), dw(C, 0.0);
  layernorm_backward(dx.data(), dw.data(), dout.data(), x.data(), w.data(), mean.data(), rstd.data(), N, C, GradientMode::Overwrite);
  EXPECT_LE(max_rel_error(dx, numeric_gradient(f, x)), kTol);
  EXPECT_LE(max_rel_error(dw, numeric_gradient(f, w)), kTol);
}

TEST(Layers, GeluBackwardMatchesCentralDifferences) {
  std::mt19937_64 rng(3);
  const int n = 50;
  auto x = random_vec(n, rng, -4, 4), dout = random_vec(n, rng);
  std::vector<double> y(n);
  auto f = [&]() { gelu_forward(y.data(), x.data(), n); return dot(y, dout); };
  std::vector<double> dx(n, 0.0);
  gelu_backward(dx.data(), x.data(), dout.data(), n);
  EXPECT_LE(max_rel_error(dx, numeric_gradient(f, x)), kTol);
  // Exact erf form: gelu(1) = 0.5 (1 + erf(1/sqrt 2)) = 0.8413447460685429.
  double one = 1, g1;
  gelu_forward(&g1, &one, 1);
  EXPECT_NEAR(g1, 0.8413447460685429, 1e-15);
}

class AttentionGrad : public ::testing::TestWithParam<bool> {};
TEST_P(AttentionGrad, BackwardMatchesCentralDifferences) {
  const bool masked = GetParam();
  std::mt19937_64 rng(4);
  const int B = 2, T = 3, C = 4, NH = 2;
  auto qkv = random_vec(B * T * 3 * C, rng, -2, 2), dout = random_vec(B * T * C, rng);
  std::vector<double> mask(B * NH * T * T);
  dropout_mask(mask.data(), static_cast<int64_t>(mask.size()), 0.3, 11, 0, 0);
  std::vector<double> y(B * T * C), att(B * NH * T * T);
  const double* m = masked ? mask.data() : nullptr;
  auto f = [&]() { attention_forward(y.data(), att.data(), qkv.data(), m, B, T, C, NH); return dot(y, dout); };
  f();
  std::vector<double> dqkv(qkv.size(), 0.0);
  attention_backward(dqkv.data(), dout.data(), qkv.data(), att.data(), m, B, T, C, NH);
  EXPECT_LE(max_rel_error(dqkv, numeric_gradient(f, qkv)), kTol);
  // Rows of att are probabilities over all T tokens (no causal mask).
  for (int r = 0; r < B * NH * T; ++r) {
    double s = 0;
    for (int j = 0; j < T; ++j) { s += att[r * T + j]; EXPECT_GT(att[r * T + j], 0.0); }
    EXPECT_NEAR(s, 1.0, 1e-14);
  }
}
INSTANTIATE_TEST_SUITE_P(Mask, AttentionGrad, ::testing::Values(false, true));

// The forward's row bands (transformer.cpp) run attention on a range of query rows at a time: any
// split of the B*T rows, crossing batch items or not, gives the whole call's bits in out and att.
template <class S>
void check_attention_rows(uint64_t seed) {
  std::mt19937_64 rng(seed);
  const int B = 3, T = 11, C = 12, NH = 3;
  const auto qd = random_vec(B * T * 3 * C, rng, -2, 2);
  const std::vector<S> qkv(qd.begin(), qd.end());
  std::vector<S> y(B * T * C), att(B * NH * T * T);
  attention_forward(y.data(), att.data(), qkv.data(), static_cast<const S*>(nullptr), B, T, C, NH);
  for (const std::vector<int64_t>& cuts : {std::vector<int64_t>{0, 33}, {0, 5, 33}, {0, 11, 22, 33}, {0, 4, 8, 12, 16, 20, 24, 28, 32, 33},
                                          {0, 1, 20, 21, 33}}) {
    std::vector<S> yb(y.size(), S(-7)), attb(att.size(), S(-7));
    for (size_t i = 0; i + 1 < cuts.size(); ++i)
      attention_forward_rows(yb.data(), attb.data(), qkv.data(), B, T, C, NH, cuts[i], cuts[i + 1]);
    EXPECT_TRUE(std::memcmp(yb.data(), y.data(), sizeof(S) * y.size()) == 0) << "out, " << cuts.size() - 1 << " ranges";
    EXPECT_TRUE(std::memcmp(attb.data(), att.data(), sizeof(S) * att.size()) == 0) << "att, " << cuts.size() - 1 << " ranges";
  }
  std::vector<S> yb(y.size()), attb(att.size());
  EXPECT_THROW(attention_forward_rows(yb.data(), attb.data(), qkv.data(), B, T, C, NH, 5, 34), miso::Error);
  EXPECT_THROW(attention_forward_rows(yb.data(), attb.data(), qkv.data(), B, T, C, NH, 6, 5), miso::Error);
}
TEST(Layers, AttentionOnRangesOfQueryRowsGivesTheWholeCallsBits) {
  check_attention_rows<float>(21);
  check_attention_rows<double>(22);
}

TEST(Layers, DropoutMaskIsDeterministicAndHasTheRightRate) {
  const int64_t n = 100000;
  std::vector<float> a(n), b(n), c(n);
  dropout_mask(a.data(), n, 0.1, 5, 1, 2);
  dropout_mask(b.data(), n, 0.1, 5, 1, 2);
  dropout_mask(c.data(), n, 0.1, 5, 2, 2);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  int64_t zeros = 0;
  for (float v : a) {
    if (v == 0.f) ++zeros;
    else EXPECT_FLOAT_EQ(v, 1.f / 0.9f);
  }
  EXPECT_NEAR(static_cast<double>(zeros) / n, 0.1, 0.005);
  std::vector<double> x = {1, 2, 3}, m = {0, 2, 0.5}, y(3), dx(3, 1.0), dy = {1, 1, 1};
  dropout_forward(y.data(), x.data(), m.data(), 3);
  EXPECT_EQ(y, (std::vector<double>{0, 4, 1.5}));
  dropout_backward(dx.data(), dy.data(), m.data(), 3);
  EXPECT_EQ(dx, (std::vector<double>{1, 3, 1.5}));
}

}  // namespace
}  // namespace miso::nn
