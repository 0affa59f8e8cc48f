// The GPU training layers (cuda/nn/train_layers.cu) against their CPU references (host/nn/layers.cpp,
// host/nn/adamw.cpp, the position / tanh steps of host/nn/transformer.cpp) on fresh random inputs per
// run (the seed is printed on failure), in float and double, small odd shapes and the paper's ones.
// Bounds, with rms the root mean square of the CPU result:
//   double: |gpu - cpu| <= 1e-12 rms + 1e-10 |cpu|      float: |gpu - cpu| <= 1e-5 rms + 1e-4 |cpu|
// Bit-equal: dropout masks, AdamW over several steps, parameter gradients left alone by Ignore, and the
// clipped gradients given the device's norm (which must match the CPU's to 1e-12 relative).
// Overwritten outputs are poisoned with NaN before each launch; the comparison fails on any NaN left.
#include <cuda_runtime_api.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "common/allclose.hpp"
#include "cuda/common/buffer.h"
#include "cuda/nn/train_layers.h"
#include "host/nn/adamw.hpp"
#include "host/nn/layers.hpp"
#include "miso/error.hpp"

namespace miso {
namespace {

using nn::GradientMode;
constexpr GradientMode kModes[] = {GradientMode::Ignore, GradientMode::Overwrite, GradientMode::Accumulate};
const char* mode_name(GradientMode m) { return m == GradientMode::Ignore ? "Ignore" : m == GradientMode::Overwrite ? "Overwrite" : "Accumulate"; }

// cuda::visible_device_count() (cuda/device_info.h) lives in miso_cuda, which this test does not link
// (miso_cuda_train only); the same check, spelled out.
int visible_devices() {
  int n = 0;
  if (cudaGetDeviceCount(&n) != cudaSuccess) {
    cudaGetLastError();
    return 0;
  }
  return n;
}
#define MISO_SKIP_WITHOUT_GPU() \
  if (visible_devices() == 0) GTEST_SKIP() << "no CUDA device visible"

uint64_t fresh_seed() {
  std::random_device rd;
  return (static_cast<uint64_t>(rd()) << 32) ^ rd();
}

template <class S>
std::vector<S> randn(std::mt19937_64& g, size_t n, double sd = 1.0) {
  std::normal_distribution<double> d(0.0, sd);
  std::vector<S> v(n);
  for (auto& x : v) x = static_cast<S>(d(g));
  return v;
}

template <class S>
cuda::DeviceBuffer<S> up(const std::vector<S>& h) {
  cuda::DeviceBuffer<S> d(h.size());
  d.upload(h.data(), h.size());
  return d;
}
template <class S>
cuda::DeviceBuffer<S> poisoned(size_t n) {
  cuda::DeviceBuffer<S> d(n);
  d.fill_bytes(0xFF);
  return d;
}

template <class S>
test::Tol tol_for(const std::vector<S>& ref) {
  double ss = 0;
  for (S v : ref) ss += static_cast<double>(v) * v;
  const double rms = ref.empty() ? 0 : std::sqrt(ss / ref.size());
  return sizeof(S) == 8 ? test::Tol{1e-12 * rms, 1e-10} : test::Tol{1e-5 * rms, 1e-4};
}
template <class S>
::testing::AssertionResult close(const cuda::DeviceBuffer<S>& got, const std::vector<S>& ref) {
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
  return test::allclose(got.to_host(), ref, tol_for(ref));
}
template <class S>
::testing::AssertionResult bit_equal(const std::vector<S>& a, const std::vector<S>& b) {
  if (a.size() != b.size()) return ::testing::AssertionFailure() << "size " << a.size() << " vs " << b.size();
  for (size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], sizeof(S)) != 0)
      return ::testing::AssertionFailure() << "first bit difference at " << i << ": " << a[i] << " vs " << b[i];
  return ::testing::AssertionSuccess();
}

template <class S>
class TrainLayers : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(TrainLayers, Scalars);

TYPED_TEST(TrainLayers, Linear) {
  using S = TypeParam;
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  cuda::Blas blas(nullptr);
  struct Shape { int N, IC, OC; };
  for (const Shape sh : {Shape{7, 12, 36}, Shape{7, 12, 5}, Shape{120, 64, 192}, Shape{2560, 256, 64}, Shape{2560, 64, 256}}) {
    const int N = sh.N, IC = sh.IC, OC = sh.OC;
    SCOPED_TRACE("N " + std::to_string(N) + " IC " + std::to_string(IC) + " OC " + std::to_string(OC));
    const auto inp = randn<S>(g, size_t(N) * IC), w = randn<S>(g, size_t(OC) * IC, 0.2), b = randn<S>(g, OC);
    const auto dout = randn<S>(g, size_t(N) * OC);
    auto d_inp = up(inp), d_w = up(w), d_b = up(b), d_dout = up(dout);
    for (const bool bias : {false, true}) {
      std::vector<S> ref(size_t(N) * OC);
      nn::linear_forward(ref.data(), inp.data(), w.data(), bias ? b.data() : nullptr, N, IC, OC);
      auto d_out = poisoned<S>(ref.size());
      cuda::train::linear_forward(blas, d_out.data(), d_inp.data(), d_w.data(), bias ? d_b.data() : nullptr, N, IC, OC);
      EXPECT_TRUE(close(d_out, ref)) << "forward, bias " << bias;
    }
    for (const GradientMode mode : kModes) {
      for (const bool with_dinp : {true, false}) {
        SCOPED_TRACE(std::string(mode_name(mode)) + (with_dinp ? " with dinp" : " without dinp"));
        const auto dinp0 = randn<S>(g, size_t(N) * IC), dw0 = randn<S>(g, w.size()), db0 = randn<S>(g, OC);
        auto dinp = dinp0, dw = dw0, db = db0;
        nn::linear_backward(with_dinp ? dinp.data() : nullptr, dw.data(), db.data(), dout.data(), inp.data(), w.data(), N, IC, OC, mode);
        auto d_dinp = up(dinp0);
        auto d_dw = mode == GradientMode::Overwrite ? poisoned<S>(dw.size()) : up(dw0);
        auto d_db = mode == GradientMode::Overwrite ? poisoned<S>(db.size()) : up(db0);
        cuda::train::linear_backward(blas, with_dinp ? d_dinp.data() : nullptr, d_dw.data(), d_db.data(), d_dout.data(), d_inp.data(),
                                     d_w.data(), N, IC, OC, mode);
        EXPECT_TRUE(close(d_dinp, dinp)) << "dinp";
        if (mode == GradientMode::Ignore) {
          EXPECT_TRUE(bit_equal(d_dw.to_host(), dw0)) << "Ignore changed dw";
          EXPECT_TRUE(bit_equal(d_db.to_host(), db0)) << "Ignore changed db";
        } else {
          EXPECT_TRUE(close(d_dw, dw)) << "dw";
          EXPECT_TRUE(close(d_db, db)) << "db";
        }
      }
    }
  }
}

TYPED_TEST(TrainLayers, LayerNorm) {
  using S = TypeParam;
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  struct Shape { int N, C; };
  for (const Shape sh : {Shape{7, 12}, Shape{1, 5}, Shape{120, 64}, Shape{2560, 64}, Shape{130, 300}}) {
    const int N = sh.N, C = sh.C;
    SCOPED_TRACE("N " + std::to_string(N) + " C " + std::to_string(C));
    auto inp = randn<S>(g, size_t(N) * C, 2.0);
    for (size_t i = 0; i < inp.size(); ++i) inp[i] += S(i % 3);  // nonzero means
    const auto w = randn<S>(g, C), dout = randn<S>(g, size_t(N) * C);
    std::vector<S> out(inp.size()), mean(N), rstd(N);
    nn::layernorm_forward(out.data(), mean.data(), rstd.data(), inp.data(), w.data(), N, C);
    auto d_inp = up(inp), d_w = up(w), d_dout = up(dout);
    auto d_out = poisoned<S>(out.size()), d_mean = poisoned<S>(N), d_rstd = poisoned<S>(N);
    cuda::train::layernorm_forward(d_out.data(), d_mean.data(), d_rstd.data(), d_inp.data(), d_w.data(), N, C, nullptr);
    EXPECT_TRUE(close(d_out, out)) << "out";
    EXPECT_TRUE(close(d_mean, mean)) << "mean";
    EXPECT_TRUE(close(d_rstd, rstd)) << "rstd";
    // Backward from the CPU's mean / rstd, so that only the backward is compared.
    auto d_mean_ref = up(mean), d_rstd_ref = up(rstd);
    cuda::DeviceBuffer<S> work(static_cast<size_t>(cuda::train::layernorm_backward_work(N, C)));
    for (const GradientMode mode : kModes) {
      for (const bool with_work : {true, false}) {
        SCOPED_TRACE(std::string(mode_name(mode)) + (with_work ? " with work" : " without work"));
        const auto dinp0 = randn<S>(g, inp.size()), dw0 = randn<S>(g, C);
        auto dinp = dinp0, dw = dw0;
        nn::layernorm_backward(dinp.data(), dw.data(), dout.data(), inp.data(), w.data(), mean.data(), rstd.data(), N, C, mode);
        auto d_dinp = up(dinp0);
        auto d_dw = mode == GradientMode::Overwrite ? poisoned<S>(C) : up(dw0);
        work.fill_bytes(0xFF);
        cuda::train::layernorm_backward(d_dinp.data(), d_dw.data(), d_dout.data(), d_inp.data(), d_w.data(), d_mean_ref.data(),
                                        d_rstd_ref.data(), N, C, mode, nullptr, with_work ? work.data() : nullptr);
        EXPECT_TRUE(close(d_dinp, dinp)) << "dinp";
        if (mode == GradientMode::Ignore) EXPECT_TRUE(bit_equal(d_dw.to_host(), dw0)) << "Ignore changed dw";
        else EXPECT_TRUE(close(d_dw, dw)) << "dw";
      }
    }
  }
}

TYPED_TEST(TrainLayers, Elementwise) {
  using S = TypeParam;
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  for (const int64_t n : {int64_t{1}, int64_t{7}, int64_t{40960} * 256 / 64 + 3}) {
    SCOPED_TRACE("n " + std::to_string(n));
    const auto x = randn<S>(g, n, 2.0), a = randn<S>(g, n), b = randn<S>(g, n), y0 = randn<S>(g, n);
    auto d_x = up(x), d_a = up(a), d_b = up(b);
    {  // GELU
      std::vector<S> out(n), dinp = y0;
      nn::gelu_forward(out.data(), x.data(), n);
      nn::gelu_backward(dinp.data(), x.data(), a.data(), n);
      auto d_out = poisoned<S>(n);
      auto d_dinp = up(y0);
      cuda::train::gelu_forward(d_out.data(), d_x.data(), n, nullptr);
      cuda::train::gelu_backward(d_dinp.data(), d_x.data(), d_a.data(), n, nullptr);
      EXPECT_TRUE(close(d_out, out)) << "gelu_forward";
      EXPECT_TRUE(close(d_dinp, dinp)) << "gelu_backward";
    }
    {  // tanh, as transformer.cpp's output head
      std::vector<S> out = x, dpre(n);
      for (auto& v : out) v = std::tanh(v);
      for (int64_t i = 0; i < n; ++i) dpre[i] = a[i] * (S(1) - out[i] * out[i]);
      auto d_y = up(x), d_out = up(out);
      auto d_dpre = poisoned<S>(n);
      cuda::train::tanh_forward(d_y.data(), n, nullptr);
      cuda::train::tanh_backward(d_dpre.data(), d_a.data(), d_out.data(), n, nullptr);
      EXPECT_TRUE(close(d_y, out)) << "tanh_forward";
      EXPECT_TRUE(close(d_dpre, dpre)) << "tanh_backward";
    }
    {  // y = a b (dropout_forward), y += x, y += a b (dropout_backward): exact in IEEE arithmetic
      std::vector<S> prod(n), sum = y0, macc = y0;
      nn::dropout_forward(prod.data(), a.data(), b.data(), n);
      for (int64_t i = 0; i < n; ++i) sum[i] += x[i];
      nn::dropout_backward(macc.data(), a.data(), b.data(), n);
      auto d_prod = poisoned<S>(n);
      auto d_sum = up(y0), d_macc = up(y0);
      cuda::train::multiply(d_prod.data(), d_a.data(), d_b.data(), n, nullptr);
      cuda::train::add_inplace(d_sum.data(), d_x.data(), n, nullptr);
      cuda::train::multiply_accumulate(d_macc.data(), d_a.data(), d_b.data(), n, nullptr);
      EXPECT_TRUE(bit_equal(d_prod.to_host(), prod)) << "multiply";
      EXPECT_TRUE(bit_equal(d_sum.to_host(), sum)) << "add_inplace";
      EXPECT_TRUE(bit_equal(d_macc.to_host(), macc)) << "multiply_accumulate";
    }
  }
}

TYPED_TEST(TrainLayers, Attention) {
  using S = TypeParam;
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  struct Shape { int B, T, C, NH; };
  // The limits T = 64 and head dim 128 (the latter in float only: double's backward tiles exceed shared memory).
  const Shape largest = sizeof(S) == 4 ? Shape{2, 64, 128, 1} : Shape{2, 64, 128, 2};
  for (const Shape sh : {Shape{2, 5, 12, 3}, Shape{1, 1, 4, 1}, Shape{3, 40, 64, 2}, Shape{64, 40, 64, 2}, Shape{2, 33, 24, 4}, largest}) {
    const int B = sh.B, T = sh.T, C = sh.C, NH = sh.NH;
    SCOPED_TRACE("B " + std::to_string(B) + " T " + std::to_string(T) + " C " + std::to_string(C) + " NH " + std::to_string(NH));
    const size_t n_qkv = size_t(B) * T * 3 * C, n_att = size_t(B) * NH * T * T, n_out = size_t(B) * T * C;
    const auto qkv = randn<S>(g, n_qkv, 1.5), dout = randn<S>(g, n_out);
    std::vector<S> mask(n_att);
    nn::dropout_mask(mask.data(), int64_t(n_att), 0.2, seed, 1u, 7u, 0);
    auto d_qkv = up(qkv), d_dout = up(dout), d_mask = up(mask);
    for (const bool masked : {false, true}) {
      SCOPED_TRACE(masked ? "dropout mask" : "no mask");
      const S* m = masked ? mask.data() : nullptr;
      const S* d_m = masked ? d_mask.data() : nullptr;
      std::vector<S> out(n_out), att(n_att);
      nn::attention_forward(out.data(), att.data(), qkv.data(), m, B, T, C, NH);
      auto d_out = poisoned<S>(n_out), d_att = poisoned<S>(n_att);
      cuda::train::attention_forward(d_out.data(), d_att.data(), d_qkv.data(), d_m, B, T, C, NH, nullptr);
      EXPECT_TRUE(close(d_out, out)) << "out";
      EXPECT_TRUE(close(d_att, att)) << "att";
      // Backward from the CPU's probabilities.
      const auto dqkv0 = randn<S>(g, n_qkv);
      auto dqkv = dqkv0;
      nn::attention_backward(dqkv.data(), dout.data(), qkv.data(), att.data(), m, B, T, C, NH);
      auto d_att_ref = up(att), d_dqkv = up(dqkv0);
      cuda::train::attention_backward(d_dqkv.data(), d_dout.data(), d_qkv.data(), d_att_ref.data(), d_m, B, T, C, NH, nullptr);
      EXPECT_TRUE(close(d_dqkv, dqkv)) << "dqkv";
    }
  }
}

TYPED_TEST(TrainLayers, DropoutMaskBitEqual) {
  using S = TypeParam;
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  const uint32_t stream = static_cast<uint32_t>(g()), site = static_cast<uint32_t>(g() % 16);
  for (const int64_t n : {int64_t{1}, int64_t{7}, int64_t{1001}, int64_t{64} * 2 * 40 * 40 + 3})
    for (const int64_t first : {int64_t{0}, int64_t{3}, int64_t{12345}, (int64_t{1} << 32) + 6})
      for (const double p : {0.1, 0.5}) {
        SCOPED_TRACE("n " + std::to_string(n) + " first " + std::to_string(first) + " p " + std::to_string(p));
        std::vector<S> ref(n);
        nn::dropout_mask(ref.data(), n, p, seed, stream, site, first);
        auto d = poisoned<S>(n);
        cuda::train::dropout_mask(d.data(), n, p, seed, stream, site, first, nullptr);
        EXPECT_TRUE(bit_equal(d.to_host(), ref));
      }
}

TYPED_TEST(TrainLayers, Positions) {
  using S = TypeParam;
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  struct Shape { int B, T, C; };
  for (const Shape sh : {Shape{2, 5, 12}, Shape{3, 40, 64}, Shape{1024, 40, 64}}) {
    const int B = sh.B, T = sh.T, C = sh.C;
    SCOPED_TRACE("B " + std::to_string(B) + " T " + std::to_string(T) + " C " + std::to_string(C));
    const size_t tc = size_t(T) * C, n = size_t(B) * tc;
    const S scale = S(1) / std::sqrt(S(C));
    const auto x0 = randn<S>(g, n), pos = randn<S>(g, tc), dx = randn<S>(g, n);
    // transformer.cpp's loops
    auto x = x0;
    for (int b = 0; b < B; ++b)
      for (size_t i = 0; i < tc; ++i) x[b * tc + i] += scale * pos[i];
    auto d_x = up(x0), d_pos = up(pos), d_dx = up(dx);
    cuda::train::add_positions(d_x.data(), d_pos.data(), scale, B, T, C, nullptr);
    EXPECT_TRUE(bit_equal(d_x.to_host(), x)) << "add_positions";
    std::vector<S> gp(tc, S(0));
    for (int b = 0; b < B; ++b)
      for (size_t i = 0; i < tc; ++i) gp[i] += dx[b * tc + i];
    for (const GradientMode mode : kModes) {
      SCOPED_TRACE(mode_name(mode));
      const auto g0 = randn<S>(g, tc);
      auto gpos = g0;
      for (size_t i = 0; i < tc; ++i) {
        if (mode == GradientMode::Overwrite) gpos[i] = scale * gp[i];
        else if (mode == GradientMode::Accumulate) gpos[i] += scale * gp[i];
      }
      auto d_g = mode == GradientMode::Overwrite ? poisoned<S>(tc) : up(g0);
      cuda::train::positions_backward(d_g.data(), d_dx.data(), scale, B, T, C, mode, nullptr);
      if (mode == GradientMode::Ignore) EXPECT_TRUE(bit_equal(d_g.to_host(), g0));
      else EXPECT_TRUE(close(d_g, gpos));
    }
  }
}

// AdamW: bit-equal to the CPU over several steps, with a trainable mask and without.
TEST(TrainLayersOptimizer, AdamWBitEqual) {
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  for (const bool masked : {false, true}) {
    SCOPED_TRACE(masked ? "trainable mask" : "all trainable");
    const int64_t n = 4099;
    // Parameter tensors of random sizes; with the mask, every third one frozen (as ln_f).
    std::vector<nn::ParamSpec> specs;
    std::vector<uint8_t> trainable(n, 1);
    for (int64_t off = 0, k = 0; off < n; ++k) {
      const int64_t size = std::min<int64_t>(n - off, 1 + static_cast<int64_t>(g() % 300));
      nn::ParamSpec p;
      p.name = "t" + std::to_string(k);
      p.offset = off;
      p.size = size;
      p.trainable = !masked || k % 3 != 1;
      for (int64_t i = off; i < off + size; ++i) trainable[i] = p.trainable ? 1 : 0;
      specs.push_back(p);
      off += size;
    }
    nn::AdamWOptions o;
    o.lr = 1e-2;
    o.weight_decay = 0.1;
    cuda::train::AdamWParams od;
    od.lr = o.lr; od.beta1 = o.beta1; od.beta2 = o.beta2; od.eps = o.eps; od.weight_decay = o.weight_decay;
    auto params = randn<float>(g, n);
    nn::AdamWState st = nn::make_adamw_state(n);
    auto d_p = up(params), d_m = up(st.m), d_v = up(st.v);
    auto d_tr = up(trainable);
    for (int step = 1; step <= 6; ++step) {
      SCOPED_TRACE("step " + std::to_string(step));
      auto grads = randn<float>(g, n, step == 3 ? 1e-3 : 1.0);
      grads[0] = 0.f;  // a zero gradient: v may stay 0, denom = eps
      nn::adamw_step(o, st, params.data(), grads.data(), specs);
      auto d_g = up(grads);
      cuda::train::adamw_step(od, st.step, d_p.data(), d_m.data(), d_v.data(), d_g.data(), masked ? d_tr.data() : nullptr, n, nullptr);
      MISO_CUDA_CHECK(cudaDeviceSynchronize());
      EXPECT_TRUE(bit_equal(d_p.to_host(), params)) << "params";
      EXPECT_TRUE(bit_equal(d_m.to_host(), st.m)) << "m";
      EXPECT_TRUE(bit_equal(d_v.to_host(), st.v)) << "v";
    }
  }
}

TEST(TrainLayersOptimizer, ClipGradNorm) {
  MISO_SKIP_WITHOUT_GPU();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 g(seed);
  for (const int64_t n : {int64_t{1}, int64_t{1000}, int64_t{123457}, int64_t{3000001}}) {
    const auto grads = randn<float>(g, n, 0.1);
    double ss = 0;
    for (float v : grads) ss += double(v) * v;
    for (const double factor : {0.5, 2.0}) {  // clipping, not clipping
      const double max_norm = factor * std::sqrt(ss);
      SCOPED_TRACE("n " + std::to_string(n) + " max_norm / norm " + std::to_string(factor));
      auto ref = grads;
      const double norm_ref = nn::clip_grad_norm(ref.data(), n, max_norm);
      auto d_g = up(grads);
      cuda::DeviceBuffer<double> d_norm(1), work(static_cast<size_t>(cuda::train::clip_work_doubles(n)));
      d_norm.fill_bytes(0xFF);
      work.fill_bytes(0xFF);
      cuda::train::clip_grad_norm(d_g.data(), n, max_norm, d_norm.data(), work.data(), nullptr);
      const double norm = d_norm.to_host()[0];
      EXPECT_NEAR(norm, norm_ref, 1e-12 * norm_ref);
      const auto got = d_g.to_host();
      // Given the device's norm the scaling is exact; against the CPU within a last-bit coefficient difference.
      auto expect = grads;
      const double coef = max_norm / (norm + 1e-6);
      if (coef < 1)
        for (auto& v : expect) v *= static_cast<float>(coef);
      EXPECT_TRUE(bit_equal(got, expect));
      EXPECT_TRUE(test::allclose(got, ref, test::Tol{0, 1e-6}));
      if (factor > 1) EXPECT_TRUE(bit_equal(got, grads)) << "no clipping must leave the gradients alone";
      // The same n, the same order: the norm repeats bit for bit.
      auto d_g2 = up(grads);
      cuda::train::clip_grad_norm(d_g2.data(), n, max_norm, d_norm.data(), work.data(), nullptr);
      const double norm2 = d_norm.to_host()[0];
      EXPECT_EQ(std::memcmp(&norm, &norm2, sizeof(double)), 0) << norm << " vs " << norm2;
    }
  }
}

TEST(TrainLayersErrors, BadInputThrows) {
  MISO_SKIP_WITHOUT_GPU();
  cuda::DeviceBuffer<float> buf(1 << 16);
  float* p = buf.data();
  cuda::Blas blas(nullptr);
  using namespace cuda::train;
  EXPECT_THROW(attention_forward(p, p, p, static_cast<const float*>(nullptr), 1, 65, 64, 2, nullptr), Error);  // T too large
  EXPECT_THROW(attention_backward(p, p, p, p, static_cast<const float*>(nullptr), 1, 65, 64, 2, nullptr), Error);
  EXPECT_THROW(attention_forward(p, p, p, static_cast<const float*>(nullptr), 1, 5, 12, 5, nullptr), Error);  // C % NH != 0
  EXPECT_THROW(attention_forward(p, p, p, static_cast<const float*>(nullptr), 1, 5, 258, 2, nullptr), Error);  // head dim 129
  EXPECT_THROW(attention_forward(p, p, p, static_cast<const float*>(nullptr), -1, 5, 12, 3, nullptr), Error);
  EXPECT_THROW(linear_forward(blas, p, p, p, static_cast<const float*>(nullptr), -1, 4, 4), Error);
  EXPECT_THROW(linear_backward(blas, p, p, p, p, p, p, 4, 0, 4, GradientMode::Overwrite), Error);
  EXPECT_THROW(layernorm_forward(p, p, p, p, p, 4, 0, nullptr), Error);
  EXPECT_THROW(gelu_forward(p, p, -1, nullptr), Error);
  EXPECT_THROW(dropout_mask(p, 10, 1.0, 1, 0, 0, 0, nullptr), Error);
  EXPECT_THROW(dropout_mask(p, 10, 0.1, 1, 0, 0, -4, nullptr), Error);
  EXPECT_THROW(adamw_step(AdamWParams{}, 0, p, p, p, p, nullptr, 10, nullptr), Error);
  MISO_CUDA_CHECK(cudaDeviceSynchronize());  // nothing was launched by the failed calls
}

}  // namespace
}  // namespace miso
