// The AVX2 + FMA kernels of host/nn/cpu_kernels.cpp against double-precision references on fresh
// random inputs (relative error bounds; NaN never passes a bound), their lane contract (an element
// gets the same bits wherever it sits: in a full vector, a masked tail, a row block or a row alone),
// the whole float forward on both kernel sets, and the MISO_CPU_KERNELS choice.
// On a CPU without AVX2 and FMA the AVX2 tests skip, saying so; the generic set is tested everywhere.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "host/nn/cpu_kernels.hpp"
#include "host/nn/layers.hpp"
#include "host/nn/transformer.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"

namespace miso::nn {
namespace {

#define MISO_REQUIRE_AVX2() \
  if (!cpu_has_avx2_fma()) GTEST_SKIP() << "this CPU lacks AVX2 or FMA: the generic kernels run instead"

uint64_t fresh_seed() { return std::random_device{}(); }

std::vector<float> normals(size_t n, std::mt19937_64& g, double sd = 1) {
  std::normal_distribution<double> d(0, sd);
  std::vector<float> v(n);
  for (auto& x : v) x = float(d(g));
  return v;
}
int pad8(int n) { return (n + 7) / 8 * 8; }

// Within `bound` of the reference, relative to `scale`; false for NaN.
bool close(double got, double want, double scale, double bound) { return std::abs(got - want) <= bound * scale; }

TEST(CpuKernels, Avx2GemmMatchesADoubleProduct) {
  MISO_REQUIRE_AVX2();
  const uint64_t seed = fresh_seed();
  std::mt19937_64 g(seed);
  for (int rows : {1, 2, 3, 4, 5, 7, 9, 40})
    for (int depth : {1, 3, 8, 17, 64, 256})
      for (int cols : {1, 5, 8, 13, 24, 40, 64, 192}) {
        const int cp = pad8(cols), lda = depth + 3, ldc = cp + 8;
        const auto a = normals(size_t(rows) * lda, g);
        auto b = normals(size_t(depth) * cp, g);
        for (int k = 0; k < depth; ++k)
          for (int j = cols; j < cp; ++j) b[size_t(k) * cp + j] = 0;  // the padding, as layers.cpp packs it
        std::vector<float> c(size_t(rows) * ldc, NAN);
        avx2::gemm(a.data(), lda, b.data(), cp, depth, cols, c.data(), ldc, rows);
        for (int r = 0; r < rows; ++r)
          for (int j = 0; j < cp; ++j) {
            double want = 0, scale = 0;
            for (int k = 0; k < depth; ++k) {
              want += double(a[size_t(r) * lda + k]) * b[size_t(k) * cp + j];
              scale += std::abs(double(a[size_t(r) * lda + k]) * b[size_t(k) * cp + j]);
            }
            const double got = c[size_t(r) * ldc + j];
            if (j >= cols) ASSERT_EQ(got, 0.0) << "padding column " << j;
            else ASSERT_TRUE(close(got, want, scale + 1e-30, 2e-7 * depth))
                << rows << "x" << depth << "x" << cols << " (" << r << ", " << j << "): " << got << " vs " << want << ", seed " << seed;
          }
      }
}

TEST(CpuKernels, Avx2GemmGivesARowItsBitsWhereverItSits) {
  MISO_REQUIRE_AVX2();
  std::mt19937_64 g(fresh_seed());
  const int rows = 23, depth = 64, cols = 40, cp = pad8(cols);
  const auto a = normals(size_t(rows) * depth, g), b = normals(size_t(depth) * cp, g);
  std::vector<float> all(size_t(rows) * cp), one(cp);
  avx2::gemm(a.data(), depth, b.data(), cp, depth, cols, all.data(), cp, rows);
  for (int r = 0; r < rows; ++r) {
    avx2::gemm(a.data() + size_t(r) * depth, depth, b.data(), cp, depth, cols, one.data(), cp, 1);
    EXPECT_EQ(std::memcmp(one.data(), all.data() + size_t(r) * cp, sizeof(float) * cp), 0) << "row " << r;
  }
}

TEST(CpuKernels, Avx2PackTransposedIsTheTranspose) {
  MISO_REQUIRE_AVX2();
  std::mt19937_64 g(fresh_seed());
  for (int OC : {1, 7, 8, 9, 24, 64, 70})
    for (int IC : {1, 5, 8, 16, 23, 64}) {
      const auto w = normals(size_t(OC) * IC, g);
      const int ld = pad8(OC) + 8;
      std::vector<float> wt(size_t(IC) * ld, 7.f);
      avx2::pack_transposed(w.data(), OC, IC, wt.data(), ld);
      for (int k = 0; k < IC; ++k)
        for (int o = 0; o < ld; ++o)
          ASSERT_EQ(wt[size_t(k) * ld + o], o < OC ? w[size_t(o) * IC + k] : 7.f) << OC << "x" << IC << " at (" << k << ", " << o << ")";
    }
}

TEST(CpuKernels, Avx2GemmPassesANaNOn) {
  MISO_REQUIRE_AVX2();
  std::vector<float> a(4 * 8, 1.f), b(8 * 8, 1.f), c(4 * 8);
  a[2 * 8 + 5] = NAN;
  avx2::gemm(a.data(), 8, b.data(), 8, 8, 8, c.data(), 8, 4);
  for (int r = 0; r < 4; ++r)
    for (int j = 0; j < 8; ++j) EXPECT_EQ(std::isnan(c[r * 8 + j]), r == 2) << r << ", " << j;
}

double gelu_ref(double x) { return 0.5 * x * std::erfc(-x / std::sqrt(2.0)); }

TEST(CpuKernels, Avx2GeluMatchesTheExactGeluInDouble) {
  MISO_REQUIRE_AVX2();
  std::vector<float> x;
  for (double v = -12; v <= 12; v += 1.0 / 1024) x.push_back(float(v));
  std::mt19937_64 g(fresh_seed());
  for (float v : normals(20000, g, 3)) x.push_back(v);
  for (float v : {0.f, -0.f, 1e-30f, -1e-30f, 1e-6f, -1e-6f, 30.f, 1e20f}) x.push_back(v);
  std::vector<float> y(x.size());
  avx2::gelu(y.data(), x.data(), static_cast<int64_t>(x.size()));
  double worst = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double want = gelu_ref(x[i]);
    // exp(-x^2/2) of a float argument: x / sqrt 2 and the argument each rounded once, a relative
    // error of up to two float ulps of x^2/2 (the deep tail, ~1e-5 at x = -12: values of ~1e-32).
    const double bound = 2e-6 + 2.4e-7 * 0.5 * double(x[i]) * x[i];
    ASSERT_TRUE(close(y[i], want, std::abs(want), bound) || std::abs(y[i] - want) < 1e-37) << "gelu(" << x[i] << ") = " << y[i] << ", want " << want;
    if (want != 0) worst = std::max(worst, std::abs(y[i] - want) / std::abs(want));
  }
  RecordProperty("worst_relative_error", std::to_string(worst));
  const float special[] = {NAN, INFINITY, -INFINITY};
  float out[3];
  avx2::gelu(out, special, 3);
  EXPECT_TRUE(std::isnan(out[0]));
  EXPECT_EQ(out[1], INFINITY);
  EXPECT_TRUE(std::isnan(out[2]));  // -inf * erfc(inf) = -inf * 0, as the generic code's -inf * (1 + erf(-inf))
}

TEST(CpuKernels, Avx2GeluOfAnElementInAMaskedTailIsItsFullVectorBits) {
  MISO_REQUIRE_AVX2();
  std::mt19937_64 g(fresh_seed());
  const auto x = normals(64, g, 2);
  std::vector<float> full(64);
  avx2::gelu(full.data(), x.data(), 64);
  for (int n = 1; n <= 40; ++n) {
    std::vector<float> part(size_t(n) + 1, 7.f);
    avx2::gelu(part.data(), x.data(), n);
    EXPECT_EQ(std::memcmp(part.data(), full.data(), sizeof(float) * n), 0) << "n = " << n;
    EXPECT_EQ(part[n], 7.f) << "wrote past the end, n = " << n;
  }
}

TEST(CpuKernels, Avx2LayernormMatchesADoubleLayernorm) {
  MISO_REQUIRE_AVX2();
  std::mt19937_64 g(fresh_seed());
  for (int C : {1, 3, 6, 8, 12, 36, 64, 100}) {
    const int rows = 5;
    const auto x = normals(size_t(rows) * C, g, 2), w = normals(C, g);
    std::vector<float> y(size_t(rows) * C + 1, 7.f), mean(rows), rstd(rows);
    avx2::layernorm_rows(y.data(), mean.data(), rstd.data(), x.data(), w.data(), rows, C);
    EXPECT_EQ(y.back(), 7.f) << "wrote past the end, C = " << C;
    for (int r = 0; r < rows; ++r) {
      double m = 0, v = 0;
      for (int c = 0; c < C; ++c) m += x[size_t(r) * C + c];
      m /= C;
      for (int c = 0; c < C; ++c) v += (x[size_t(r) * C + c] - m) * (x[size_t(r) * C + c] - m);
      const double rs = 1 / std::sqrt(v / C + 1e-5);
      EXPECT_TRUE(close(mean[r], m, 1 + std::abs(m), 1e-6)) << C;
      EXPECT_TRUE(close(rstd[r], rs, rs, 1e-5)) << C;
      for (int c = 0; c < C; ++c) {
        const double want = (x[size_t(r) * C + c] - m) * rs * w[c];
        EXPECT_TRUE(close(y[size_t(r) * C + c], want, 1 + std::abs(want), 1e-5)) << "C " << C << " row " << r << " channel " << c;
      }
    }
  }
}

TEST(CpuKernels, Avx2SoftmaxRowMatchesADoubleSoftmax) {
  MISO_REQUIRE_AVX2();
  std::mt19937_64 g(fresh_seed());
  for (int T : {1, 3, 8, 9, 40, 50})
    for (bool masked : {false, true}) {
      const float scale = 0.25f;
      auto s = normals(size_t(T), g, 4);
      const auto in = s;
      std::vector<float> mask(T);
      for (int j = 0; j < T; ++j) mask[j] = (j % 3 == 0) ? 0.f : 1.25f;
      std::vector<float> p(size_t(T) + 1, 7.f), pm(size_t(T) + 1, 7.f);
      avx2::softmax_row(s.data(), T, scale, p.data(), pm.data(), masked ? mask.data() : nullptr);
      EXPECT_EQ(p[T], 7.f);
      EXPECT_EQ(pm[T], 7.f);
      double mx = -INFINITY, total = 0;
      for (int j = 0; j < T; ++j) mx = std::max(mx, double(in[j]) * scale);
      for (int j = 0; j < T; ++j) total += std::exp(double(in[j]) * scale - mx);
      for (int j = 0; j < T; ++j) {
        const double want = std::exp(double(in[j]) * scale - mx) / total;
        EXPECT_TRUE(close(p[j], want, want, 1e-6)) << "T " << T << " j " << j << ": " << p[j] << " vs " << want;
        EXPECT_EQ(pm[j], masked ? p[j] * mask[j] : p[j]);
      }
    }
}

// The whole forward on the two sets: close (FMA and the erf round differently), never NaN.
TEST(CpuKernels, ForwardOnTheTwoSetsAgrees) {
  MISO_REQUIRE_AVX2();
  const CpuKernels before = cpu_kernels();
  std::mt19937_64 g(fresh_seed());
  for (const char* task : {"driving", "cartpole", "reacher", "toy"}) {
    const TransformerConfig c = default_config(task, 8);
    std::vector<float> params(static_cast<size_t>(param_count(c)));
    init_params(c, params.data(), g());
    for (auto& p : params) p += float(std::normal_distribution<double>(0, 0.05)(g));
    const int B = 3;
    const auto src = normals(size_t(B) * c.src_len * c.src_dim, g);
    const size_t n = size_t(B) * c.src_len * c.K * c.out_dim;
    std::vector<float> generic(n), avx(n);
    TransformerContext<float> ctx;
    set_cpu_kernels(CpuKernels::Generic);
    transformer_forward(c, params.data(), src.data(), B, generic.data(), ctx);
    set_cpu_kernels(CpuKernels::Avx2Fma);
    transformer_forward(c, params.data(), src.data(), B, avx.data(), ctx);
    double worst = 0;
    for (size_t i = 0; i < n; ++i) {
      ASSERT_TRUE(close(avx[i], generic[i], 1 + std::abs(generic[i]), 1e-4)) << task << " output " << i << ": " << avx[i] << " vs " << generic[i];
      worst = std::max(worst, std::abs(double(avx[i]) - generic[i]) / (1 + std::abs(generic[i])));
    }
    RecordProperty(std::string(task) + "_worst", std::to_string(worst));
  }
  set_cpu_kernels(before);
}

TEST(CpuKernels, TheChoiceNamesItsVariableAndRefusesWhatItCannotRun) {
  EXPECT_EQ(cpu_kernels_from("generic"), CpuKernels::Generic);
  EXPECT_EQ(cpu_kernels_from(nullptr), cpu_has_avx2_fma() ? CpuKernels::Avx2Fma : CpuKernels::Generic);
  EXPECT_EQ(cpu_kernels_from("auto"), cpu_kernels_from(""));
  try {
    cpu_kernels_from("sse9");
    FAIL() << "an unknown set was accepted";
  } catch (const miso::Error& e) {
    EXPECT_NE(std::string(e.what()).find("MISO_CPU_KERNELS"), std::string::npos) << e.what();
  }
  if (cpu_has_avx2_fma()) {
    EXPECT_EQ(cpu_kernels_from("avx2"), CpuKernels::Avx2Fma);
  } else {
    EXPECT_THROW(cpu_kernels_from("avx2"), miso::Error);
    EXPECT_THROW(set_cpu_kernels(CpuKernels::Avx2Fma), miso::Error);
  }
  EXPECT_STREQ(cpu_kernels_name(CpuKernels::Generic), "generic");
  EXPECT_STREQ(cpu_kernels_name(CpuKernels::Avx2Fma), "avx2");
}

}  // namespace
}  // namespace miso::nn
