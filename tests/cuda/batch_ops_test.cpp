// cuda/batch/batch_ops.h against CPU references, both versions (hand-written kernel, Thrust), on
// fresh random inputs (seed printed on failure) with ties, non-finite costs and problems with no
// finite candidate; outputs poisoned first. GTEST_SKIP() when no GPU is visible (the CPU
// definition of the shuffle is checked everywhere).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "cuda/batch/batch_ops.h"
#include "cuda/common/buffer.h"
#include "cuda/device_info.h"
#include "gpu_test.hpp"

namespace miso {
namespace {

using test::fresh_seed;

//! Costs on a coarse grid (many exact ties), some +inf / -inf / NaN, and whole problems non-finite.
template <class S>
std::vector<S> random_costs(int B, int K, std::mt19937_64& g) {
  std::uniform_int_distribution<int> level(0, 7), kind(0, 19);
  std::vector<S> c(static_cast<size_t>(B) * K);
  for (auto& e : c) {
    const int k = kind(g);
    e = k == 0 ? std::numeric_limits<S>::infinity() : k == 1 ? std::numeric_limits<S>::quiet_NaN()
      : k == 2 ? -std::numeric_limits<S>::infinity() : S(0.25) * S(level(g)) - S(1);
  }
  for (int b = 0; b < B; b += 11)
    for (int k = 0; k < K; ++k) c[static_cast<size_t>(b) * K + k] = std::numeric_limits<S>::quiet_NaN();
  return c;
}

template <class S>
std::vector<int> select_reference(const std::vector<S>& c, int B, int K) {
  std::vector<int> s(B, -1);
  for (int b = 0; b < B; ++b)
    for (int k = 0; k < K; ++k) {
      const S v = c[static_cast<size_t>(b) * K + k];
      if (std::isfinite(v) && (s[b] < 0 || v < c[static_cast<size_t>(b) * K + s[b]])) s[b] = k;
    }
  return s;
}

template <class S>
void expect_select(int B, int K, cuda::BatchImpl impl) {
  const std::uint64_t seed = fresh_seed();
  SCOPED_TRACE("B " + std::to_string(B) + " K " + std::to_string(K) + " " + cuda::batch_impl_name(impl) + " seed " +
               std::to_string(seed));
  std::mt19937_64 g(seed);
  const auto c = random_costs<S>(B, K, g);
  cuda::DeviceBuffer<S> d_c(c.size());
  cuda::DeviceBuffer<int> d_s(std::max(B, 1));
  d_c.upload(c.data(), c.size());
  d_s.fill_bytes(0x7F);
  cuda::BatchWorkspace ws;
  cuda::select_min_cost<S>(d_c.data(), B, K, d_s.data(), impl, ws, nullptr);
  auto got = d_s.to_host();
  got.resize(B);
  EXPECT_EQ(got, select_reference(c, B, K));
}

TEST(CudaBatch, SelectMinCostMatchesCpu) {
  MISO_REQUIRE_GPU();
  for (auto impl : {cuda::BatchImpl::kernel, cuda::BatchImpl::thrust})
    for (int B : {1, 7, 1000, 70000})
      for (int K : {1, 3, 32, 129}) {
        expect_select<float>(B, K, impl);
        expect_select<double>(B, K, impl);
      }
}

TEST(CudaBatch, ArgminHistogramMatchesCpu) {
  MISO_REQUIRE_GPU();
  for (auto impl : {cuda::BatchImpl::kernel, cuda::BatchImpl::thrust})
    for (int B : {1, 9, 5000, 300000})
      for (int K : {1, 32, 1000}) {
        const std::uint64_t seed = fresh_seed();
        SCOPED_TRACE("B " + std::to_string(B) + " K " + std::to_string(K) + " " + cuda::batch_impl_name(impl) + " seed " +
                     std::to_string(seed));
        std::mt19937_64 g(seed);
        std::uniform_int_distribution<int> d(-2, K + 1);  // -1 (no finite candidate) and out-of-range values too
        std::vector<int> sel(B);
        for (auto& s : sel) s = d(g);
        std::vector<int> ref(K, 0);
        for (int s : sel)
          if (s >= 0 && s < K) ++ref[s];
        cuda::DeviceBuffer<int> d_sel(B), d_cnt(K);
        d_sel.upload(sel.data(), B);
        d_cnt.fill_bytes(0x7F);
        cuda::BatchWorkspace ws;
        cuda::argmin_histogram(d_sel.data(), B, K, d_cnt.data(), impl, ws, nullptr);
        EXPECT_EQ(d_cnt.to_host(), ref);
      }
}

TEST(CudaBatch, ShuffleReferenceIsASeededPermutation) {
  const auto a = cuda::shuffle_permutation_reference(42, 1000), b = cuda::shuffle_permutation_reference(42, 1000),
             c = cuda::shuffle_permutation_reference(43, 1000);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  std::vector<int> s = a;
  std::sort(s.begin(), s.end());
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(s[i], i);
  int fixed = 0;
  for (int i = 0; i < 1000; ++i) fixed += a[i] == i;
  EXPECT_LT(fixed, 10);  // a uniform permutation fixes 1 point on average; P(>= 10) < 1e-6
}

TEST(CudaBatch, ShuffleIndicesMatchesCpu) {
  MISO_REQUIRE_GPU();
  cuda::BatchWorkspace ws;  // reused across sizes: the growing path
  for (int n : {1, 2, 1000, 1 << 20}) {
    const std::uint64_t seed = fresh_seed();
    SCOPED_TRACE("n " + std::to_string(n) + " seed " + std::to_string(seed));
    cuda::DeviceBuffer<int> p(n);
    p.fill_bytes(0xFF);
    cuda::shuffle_indices(seed, n, p.data(), ws, nullptr);
    EXPECT_EQ(p.to_host(), cuda::shuffle_permutation_reference(seed, n));
  }
}

TEST(CudaBatch, BadSizesThrowNamingTheArgument) {
  cuda::BatchWorkspace ws;
  try {
    cuda::select_min_cost<float>(nullptr, 4, 0, nullptr, cuda::BatchImpl::kernel, ws, nullptr);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("K >= 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(cuda::shuffle_indices(1, -3, nullptr, ws, nullptr), Error);
}

}  // namespace
}  // namespace miso
