// Tests of kernels/common/philox.hpp: Philox4x32-10 against Random123's published known answers
// (Salmon et al., kat_vectors), the (seed; a, b, c, n) -> counter/key layout that the CPU and GPU
// MPPI share (miso/solvers/mppi.hpp), and the moments of philox_normal over 1e6 draws.
#include "kernels/common/philox.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <set>

namespace miso {
namespace {

struct Kat {
  uint32_t ctr[4], key[2], out[4];
};

TEST(Philox, Random123KnownAnswers) {
  // Random123 tests/kat_vectors, the three "philox4x32 10" lines: counter (4 words), key (2), output (4).
  const Kat kats[] = {
      {{0x00000000, 0x00000000, 0x00000000, 0x00000000}, {0x00000000, 0x00000000},
       {0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8}},
      {{0xffffffff, 0xffffffff, 0xffffffff, 0xffffffff}, {0xffffffff, 0xffffffff},
       {0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd}},
      {{0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344}, {0xa4093822, 0x299f31d0},
       {0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1}},
  };
  for (const Kat& k : kats) {
    const PhiloxCounter r = philox4x32_10(PhiloxCounter{{k.ctr[0], k.ctr[1], k.ctr[2], k.ctr[3]}},
                                          PhiloxKey{{k.key[0], k.key[1]}});
    for (int i = 0; i < 4; ++i) EXPECT_EQ(r.c[i], k.out[i]) << "word " << i << " of the vector for counter " << std::hex << k.ctr[0];
  }
}

TEST(Philox, NormalUsesDocumentedCounterAndKey) {
  // philox_normal(seed, a, b, c, n): counter (n >> 1, a, b, c), key (seed low, seed high); Box-Muller
  // on words 0 and 1, radius from (w0 + 1)/2^32, angle from (w1 + 0.5)/2^32; even n cos, odd n sin.
  const uint64_t seed = 0x0123456789ABCDEFull;
  const uint32_t a = 7, b = 11, c = 13;
  for (uint32_t n : {0u, 1u, 2u, 3u, 1000u, 1001u, 0xFFFFFFFEu, 0xFFFFFFFFu}) {
    const PhiloxCounter r = philox4x32_10(PhiloxCounter{{n >> 1, a, b, c}}, PhiloxKey{{0x89ABCDEFu, 0x01234567u}});
    const double u1 = (r.c[0] + 1.0) / 4294967296.0, u2 = (r.c[1] + 0.5) / 4294967296.0;
    const double rad = std::sqrt(-2.0 * std::log(u1)), ang = 2.0 * km::kPi * u2;
    const double expected = (n & 1u) ? rad * std::sin(ang) : rad * std::cos(ang);
    EXPECT_EQ(philox_normal(seed, a, b, c, n), expected) << "n = " << n;
  }
}

TEST(Philox, UniformNeverZero) {
  EXPECT_GT(philox_uniform_open0(0u), 0.0);
  EXPECT_EQ(philox_uniform_open0(0xFFFFFFFFu), 1.0);
  EXPECT_TRUE(std::isfinite(std::log(philox_uniform_open0(0u))));
}

TEST(Philox, EveryIndexEntersTheStream) {
  const double base = philox_normal(5, 1, 2, 3, 4);
  std::set<double> seen{base};
  seen.insert(philox_normal(6, 1, 2, 3, 4));
  seen.insert(philox_normal(5 + (uint64_t{1} << 32), 1, 2, 3, 4));
  seen.insert(philox_normal(5, 9, 2, 3, 4));
  seen.insert(philox_normal(5, 1, 9, 3, 4));
  seen.insert(philox_normal(5, 1, 2, 9, 4));
  seen.insert(philox_normal(5, 1, 2, 3, 5));   // same counter, the pair's other half
  seen.insert(philox_normal(5, 1, 2, 3, 6));   // next counter
  EXPECT_EQ(seen.size(), 8u);
}

TEST(Philox, NormalMoments) {
  // n = 1e6 draws of one stream. For i.i.d. N(0, 1) the sample mean, variance, skewness and excess
  // kurtosis have standard errors sqrt(1/n), sqrt(2/n), sqrt(6/n), sqrt(24/n); the tolerances are
  // 5 standard errors, which a correct generator exceeds with probability < 6e-7 per statistic (and
  // the stream is fixed, so the outcome is deterministic). The same holds for the correlation of the
  // two halves of a Box-Muller pair (s.e. sqrt(1/(n/2))) and the two-sided 3-sigma tail fraction
  // (p = 0.0026998, s.e. sqrt(p (1 - p) / n)).
  const int n = 1000000;
  double s1 = 0, s2 = 0, s3 = 0, s4 = 0, pair = 0;
  long tail = 0;
  double prev = 0;
  for (int i = 0; i < n; ++i) {
    const double z = philox_normal(20241214, 1, 2, 3, static_cast<uint32_t>(i));
    s1 += z; s2 += z * z; s3 += z * z * z; s4 += z * z * z * z;
    if (std::fabs(z) > 3) ++tail;
    if (i & 1) pair += prev * z;
    prev = z;
  }
  const double mean = s1 / n, var = s2 / n - mean * mean;
  const double m3 = s3 / n - 3 * mean * s2 / n + 2 * mean * mean * mean;
  const double m4 = s4 / n - 4 * mean * s3 / n + 6 * mean * mean * s2 / n - 3 * mean * mean * mean * mean;
  const double skew = m3 / std::pow(var, 1.5), kurt = m4 / (var * var) - 3;
  EXPECT_LT(std::fabs(mean), 5 * std::sqrt(1.0 / n));
  EXPECT_LT(std::fabs(var - 1), 5 * std::sqrt(2.0 / n));
  EXPECT_LT(std::fabs(skew), 5 * std::sqrt(6.0 / n));
  EXPECT_LT(std::fabs(kurt), 5 * std::sqrt(24.0 / n));
  EXPECT_LT(std::fabs(pair / (n / 2)), 5 * std::sqrt(2.0 / n));
  const double p = 0.0026997960632601866;  // P(|Z| > 3)
  EXPECT_LT(std::fabs(tail - p * n), 5 * std::sqrt(p * (1 - p) * n));
  std::printf("philox_normal, 1e6 draws: mean %.2e, var-1 %.2e, skew %.2e, ex.kurt %.2e, pair corr %.2e, tail %ld\n",
              mean, var - 1, skew, kurt, pair / (n / 2), tail);
}

}  // namespace
}  // namespace miso
