// See cpu_kernels.hpp. The AVX2 functions carry target attributes instead of the file being built
// with -mavx2: no inline function of a header (Eigen's, the standard library's) is compiled here for
// AVX2, so the linker can never hand an AVX2 copy of one to the generic code of another file.
#include "host/nn/cpu_kernels.hpp"

#include <immintrin.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <string>

#include "miso/error.hpp"

namespace miso::nn {

bool cpu_has_avx2_fma() {
#if defined(__x86_64__) || defined(__i386__)
  // __builtin_cpu_init first: this may run before libgcc's own constructor has (a static initializer).
  static const bool has = (__builtin_cpu_init(), __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"));
  return has;
#else
  return false;
#endif
}

const char* cpu_kernels_name(CpuKernels k) { return k == CpuKernels::Avx2Fma ? "avx2" : "generic"; }

CpuKernels cpu_kernels_from(const char* value) {
  const std::string v = value ? value : "";
  if (v.empty() || v == "auto") return cpu_has_avx2_fma() ? CpuKernels::Avx2Fma : CpuKernels::Generic;
  if (v == "generic") return CpuKernels::Generic;
  MISO_CHECK(v == "avx2", "MISO_CPU_KERNELS: expected auto, generic or avx2 (got '", v, "')");
  MISO_CHECK(cpu_has_avx2_fma(), "MISO_CPU_KERNELS=avx2: this CPU lacks AVX2 or FMA");
  return CpuKernels::Avx2Fma;
}

namespace {
std::atomic<int>& chosen() {
  static std::atomic<int> k{static_cast<int>(cpu_kernels_from(std::getenv("MISO_CPU_KERNELS")))};
  return k;
}
}  // namespace

CpuKernels cpu_kernels() { return static_cast<CpuKernels>(chosen().load(std::memory_order_relaxed)); }

void set_cpu_kernels(CpuKernels k) {
  MISO_CHECK(k == CpuKernels::Generic || cpu_has_avx2_fma(), "set_cpu_kernels(avx2): this CPU lacks AVX2 or FMA");
  chosen().store(static_cast<int>(k), std::memory_order_relaxed);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define MISO_AVX2 __attribute__((target("avx2,fma")))
namespace avx2 {
namespace {

// MR rows x NB vectors of C: 12 accumulators, NB weight vectors and one broadcast in 16 registers.
template <int MR, int NB>
MISO_AVX2 inline void tile(const float* a, int64_t lda, const float* b, int64_t ldb, int depth, float* c, int64_t ldc) {
  // The loops over r and j unrolled before GCC's scalar replacement, which otherwise keeps acc in
  // memory and stores all 12 accumulators on every k (store-bound at half the FMA rate, perf annotate).
  __m256 acc[MR][NB];
#pragma GCC unroll 4
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int j = 0; j < NB; ++j) acc[r][j] = _mm256_setzero_ps();
  for (int k = 0; k < depth; ++k) {
    __m256 w[NB];
#pragma GCC unroll 4
    for (int j = 0; j < NB; ++j) w[j] = _mm256_loadu_ps(b + k * ldb + 8 * j);
#pragma GCC unroll 4
    for (int r = 0; r < MR; ++r) {
      const __m256 x = _mm256_broadcast_ss(a + r * lda + k);
#pragma GCC unroll 4
      for (int j = 0; j < NB; ++j) acc[r][j] = _mm256_fmadd_ps(x, w[j], acc[r][j]);
    }
  }
#pragma GCC unroll 4
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int j = 0; j < NB; ++j) _mm256_storeu_ps(c + r * ldc + 8 * j, acc[r][j]);
}

constexpr int kRows = 4, kVectors = 3;

// The last nv < kVectors vectors of a row block (nv = kVectors - 1, ..., 1).
template <int MR, int NB>
MISO_AVX2 inline void last_vectors(int nv, const float* a, int64_t lda, const float* b, int64_t ldb, int depth, float* c, int64_t ldc) {
  if constexpr (NB > 0) {
    if (nv == NB) tile<MR, NB>(a, lda, b, ldb, depth, c, ldc);
    else last_vectors<MR, NB - 1>(nv, a, lda, b, ldb, depth, c, ldc);
  }
}
template <int MR>
MISO_AVX2 void row_block(const float* a, int64_t lda, const float* b, int64_t ldb, int depth, int vectors, float* c, int64_t ldc) {
  int v = 0;
  for (; v + kVectors <= vectors; v += kVectors) tile<MR, kVectors>(a, lda, b + 8 * v, ldb, depth, c + 8 * v, ldc);
  last_vectors<MR, kVectors - 1>(vectors - v, a, lda, b + 8 * v, ldb, depth, c + 8 * v, ldc);
}
// The last m < kRows rows.
template <int MR>
MISO_AVX2 void last_rows(int m, const float* a, int64_t lda, const float* b, int64_t ldb, int depth, int vectors, float* c, int64_t ldc) {
  if constexpr (MR > 0) {
    if (m == MR) row_block<MR>(a, lda, b, ldb, depth, vectors, c, ldc);
    else last_rows<MR - 1>(m, a, lda, b, ldb, depth, vectors, c, ldc);
  }
}

MISO_AVX2 inline __m256 poly(__m256 t, __m256 c1, __m256 c0) { return _mm256_fmadd_ps(t, c1, c0); }

// exp(x) for x in [-87.3, 88.3] (clamped): x = n ln2 + r, |r| <= ln2 / 2, e^r by its Taylor series
// to r^7 (truncation < 6e-9 relative), 2^n through the exponent bits.
MISO_AVX2 inline __m256 exp_ps(__m256 x) {
  x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-87.3f)), _mm256_set1_ps(88.3f));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x);  // ln 2 in two parts (Cody and Waite)
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), r);
  // Estrin's scheme: 4 dependent operations instead of Horner's 8 (GELU and softmax are chains of these).
  const __m256 r2 = _mm256_mul_ps(r, r), r4 = _mm256_mul_ps(r2, r2);
  const __m256 a0 = poly(r, _mm256_set1_ps(1.f), _mm256_set1_ps(1.f)), a1 = poly(r, _mm256_set1_ps(1.f / 6), _mm256_set1_ps(0.5f));
  const __m256 a2 = poly(r, _mm256_set1_ps(1.f / 120), _mm256_set1_ps(1.f / 24));
  const __m256 a3 = poly(r, _mm256_set1_ps(1.f / 5040), _mm256_set1_ps(1.f / 720));
  const __m256 p = poly(r4, poly(r2, a3, a2), poly(r2, a1, a0));
  const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
}

// 0.5 x (1 + erf(x / sqrt 2)). erfc(a) = t exp(-a^2 + P(t)), t = 1 / (1 + a / 2): the Chebyshev fit of
// Press et al. (Numerical Recipes, erfcc), relative error < 1.2e-7 for every a >= 0; then
// 1 + erf(z) = 2 - erfc(z) for z >= 0 and erfc(-z) below, so the negative tail keeps its relative accuracy.
MISO_AVX2 inline __m256 gelu_ps(__m256 x) {
  const __m256 z = _mm256_mul_ps(x, _mm256_set1_ps(0.70710678118654752f));
  const __m256 a = _mm256_andnot_ps(_mm256_set1_ps(-0.f), z);
  const __m256 t = _mm256_div_ps(_mm256_set1_ps(1.f), _mm256_fmadd_ps(a, _mm256_set1_ps(0.5f), _mm256_set1_ps(1.f)));
  // P(t) = sum c_i t^i, i = 0..9, by Estrin's scheme (5 dependent operations instead of 9).
  const __m256 t2 = _mm256_mul_ps(t, t), t4 = _mm256_mul_ps(t2, t2), t8 = _mm256_mul_ps(t4, t4);
  const __m256 c01 = poly(t, _mm256_set1_ps(1.00002368f), _mm256_set1_ps(-1.26551223f));
  const __m256 c23 = poly(t, _mm256_set1_ps(0.09678418f), _mm256_set1_ps(0.37409196f));
  const __m256 c45 = poly(t, _mm256_set1_ps(0.27886807f), _mm256_set1_ps(-0.18628806f));
  const __m256 c67 = poly(t, _mm256_set1_ps(1.48851587f), _mm256_set1_ps(-1.13520398f));
  const __m256 c89 = poly(t, _mm256_set1_ps(0.17087277f), _mm256_set1_ps(-0.82215223f));
  const __m256 p = poly(t8, c89, poly(t4, poly(t2, c67, c45), poly(t2, c23, c01)));
  const __m256 erfc = _mm256_mul_ps(t, exp_ps(_mm256_fnmadd_ps(a, a, p)));
  const __m256 nonneg = _mm256_cmp_ps(z, _mm256_setzero_ps(), _CMP_GE_OQ);
  const __m256 one_plus_erf = _mm256_blendv_ps(erfc, _mm256_sub_ps(_mm256_set1_ps(2.f), erfc), nonneg);
  const __m256 y = _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5f), x), one_plus_erf);
  return _mm256_blendv_ps(y, x, _mm256_cmp_ps(x, x, _CMP_UNORD_Q));  // NaN in, NaN out (the clamps would lose it)
}

// Lanes [0, n) of 8 set (n < 8: a tail).
MISO_AVX2 inline __m256i lanes_below(int64_t n) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(n)), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}
// The sum of the 8 lanes, pairwise in a fixed order.
MISO_AVX2 inline float hsum(__m256 v) {
  __m128 x = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  x = _mm_add_ps(x, _mm_movehl_ps(x, x));
  x = _mm_add_ss(x, _mm_movehdup_ps(x));
  return _mm_cvtss_f32(x);
}
MISO_AVX2 inline float hmax(__m256 v) {
  __m128 x = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  x = _mm_max_ps(x, _mm_movehl_ps(x, x));
  x = _mm_max_ss(x, _mm_movehdup_ps(x));
  return _mm_cvtss_f32(x);
}
// Sum of x[0, n) in 8 lane partial sums (the tail masked to 0), then hsum.
MISO_AVX2 inline float sum(const float* x, int n) {
  __m256 acc = _mm256_setzero_ps();
  int i = 0;
  for (; i + 8 <= n; i += 8) acc = _mm256_add_ps(acc, _mm256_loadu_ps(x + i));
  if (i < n) acc = _mm256_add_ps(acc, _mm256_maskload_ps(x + i, lanes_below(n - i)));
  return hsum(acc);
}

}  // namespace

MISO_AVX2 void gemm(const float* a, int64_t lda, const float* b, int64_t ldb, int depth, int cols, float* c, int64_t ldc, int64_t rows) {
  const int vectors = (cols + kFloatPad - 1) / kFloatPad;
  int64_t r = 0;
  for (; r + kRows <= rows; r += kRows) row_block<kRows>(a + r * lda, lda, b, ldb, depth, vectors, c + r * ldc, ldc);
  last_rows<kRows - 1>(static_cast<int>(rows - r), a + r * lda, lda, b, ldb, depth, vectors, c + r * ldc, ldc);
}

MISO_AVX2 void gelu(float* out, const float* inp, int64_t n) {
  int64_t i = 0;
  // Four independent vectors per pass: one erfc is a chain of ~25 dependent operations, so the
  // core needs several in flight to fill its pipelines.
  for (; i + 32 <= n; i += 32) {
    const __m256 y0 = gelu_ps(_mm256_loadu_ps(inp + i)), y1 = gelu_ps(_mm256_loadu_ps(inp + i + 8));
    const __m256 y2 = gelu_ps(_mm256_loadu_ps(inp + i + 16)), y3 = gelu_ps(_mm256_loadu_ps(inp + i + 24));
    _mm256_storeu_ps(out + i, y0);
    _mm256_storeu_ps(out + i + 8, y1);
    _mm256_storeu_ps(out + i + 16, y2);
    _mm256_storeu_ps(out + i + 24, y3);
  }
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(out + i, gelu_ps(_mm256_loadu_ps(inp + i)));
  if (i < n) {
    const __m256i mask = lanes_below(n - i);
    _mm256_maskstore_ps(out + i, mask, gelu_ps(_mm256_maskload_ps(inp + i, mask)));
  }
}

MISO_AVX2 void pack_transposed(const float* w, int OC, int IC, float* wt, int ldwt) {
  const int ob = OC / 8 * 8, kb = IC / 8 * 8;
  for (int o = 0; o < ob; o += 8)
    for (int k = 0; k < kb; k += 8) {
      __m256 r[8], t[8];
      for (int i = 0; i < 8; ++i) r[i] = _mm256_loadu_ps(w + static_cast<int64_t>(o + i) * IC + k);
      // 8 x 8 transpose: interleave pairs of rows, then pairs of pairs, then swap 128-bit halves.
      for (int i = 0; i < 8; i += 2) {
        t[i] = _mm256_unpacklo_ps(r[i], r[i + 1]);
        t[i + 1] = _mm256_unpackhi_ps(r[i], r[i + 1]);
      }
      for (int i = 0; i < 8; i += 4) {
        r[i] = _mm256_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(1, 0, 1, 0));
        r[i + 1] = _mm256_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(3, 2, 3, 2));
        r[i + 2] = _mm256_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(1, 0, 1, 0));
        r[i + 3] = _mm256_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(3, 2, 3, 2));
      }
      for (int i = 0; i < 4; ++i) {
        t[i] = _mm256_permute2f128_ps(r[i], r[i + 4], 0x20);
        t[i + 4] = _mm256_permute2f128_ps(r[i], r[i + 4], 0x31);
      }
      for (int j = 0; j < 8; ++j) _mm256_storeu_ps(wt + static_cast<int64_t>(k + j) * ldwt + o, t[j]);
    }
  for (int o = 0; o < OC; ++o)
    for (int k = o < ob ? kb : 0; k < IC; ++k) wt[static_cast<int64_t>(k) * ldwt + o] = w[static_cast<int64_t>(o) * IC + k];
}

MISO_AVX2 void layernorm_rows(float* out, float* mean, float* rstd, const float* inp, const float* w, int64_t rows, int C) {
  for (int64_t r = 0; r < rows; ++r) {
    const float* x = inp + r * C;
    float* y = out + r * C;
    const float m = sum(x, C) / float(C);
    const __m256 vm = _mm256_set1_ps(m);
    __m256 acc = _mm256_setzero_ps();
    int c = 0;
    for (; c + 8 <= C; c += 8) {
      const __m256 d = _mm256_sub_ps(_mm256_loadu_ps(x + c), vm);
      acc = _mm256_fmadd_ps(d, d, acc);
    }
    if (c < C) {
      const __m256i mask = lanes_below(C - c);
      const __m256 d = _mm256_and_ps(_mm256_sub_ps(_mm256_maskload_ps(x + c, mask), vm), _mm256_castsi256_ps(mask));
      acc = _mm256_fmadd_ps(d, d, acc);
    }
    const float rs = 1.f / std::sqrt(hsum(acc) / float(C) + 1e-5f);
    const __m256 vr = _mm256_set1_ps(rs);
    for (c = 0; c + 8 <= C; c += 8)
      _mm256_storeu_ps(y + c, _mm256_mul_ps(_mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(x + c), vm), vr), _mm256_loadu_ps(w + c)));
    if (c < C) {
      const __m256i mask = lanes_below(C - c);
      const __m256 v = _mm256_mul_ps(_mm256_mul_ps(_mm256_sub_ps(_mm256_maskload_ps(x + c, mask), vm), vr), _mm256_maskload_ps(w + c, mask));
      _mm256_maskstore_ps(y + c, mask, v);
    }
    mean[r] = m;
    rstd[r] = rs;
  }
}

MISO_AVX2 void softmax_row(float* s, int T, float scale, float* prob, float* masked, const float* mask) {
  const __m256 vs = _mm256_set1_ps(scale);
  const int Tv = T / 8 * 8;
  __m256 vmax = _mm256_set1_ps(-INFINITY);
  for (int j = 0; j < Tv; j += 8) {
    const __m256 v = _mm256_mul_ps(_mm256_loadu_ps(s + j), vs);
    _mm256_storeu_ps(s + j, v);
    vmax = _mm256_max_ps(vmax, v);
  }
  const __m256i tail = lanes_below(T - Tv);
  if (Tv < T) {
    const __m256 v = _mm256_mul_ps(_mm256_maskload_ps(s + Tv, tail), vs);
    _mm256_maskstore_ps(s + Tv, tail, v);
    vmax = _mm256_max_ps(vmax, _mm256_blendv_ps(_mm256_set1_ps(-INFINITY), v, _mm256_castsi256_ps(tail)));
  }
  const __m256 mx = _mm256_set1_ps(hmax(vmax));
  __m256 acc = _mm256_setzero_ps();
  for (int j = 0; j < Tv; j += 8) {
    const __m256 e = exp_ps(_mm256_sub_ps(_mm256_loadu_ps(s + j), mx));
    _mm256_storeu_ps(s + j, e);
    acc = _mm256_add_ps(acc, e);
  }
  if (Tv < T) {
    const __m256 e = _mm256_and_ps(exp_ps(_mm256_sub_ps(_mm256_maskload_ps(s + Tv, tail), mx)), _mm256_castsi256_ps(tail));
    _mm256_maskstore_ps(s + Tv, tail, e);
    acc = _mm256_add_ps(acc, e);
  }
  const __m256 total = _mm256_set1_ps(hsum(acc));
  for (int j = 0; j < T; j += 8) {
    const __m256i m = j + 8 <= T ? _mm256_set1_epi32(-1) : tail;
    const __m256 p = _mm256_div_ps(_mm256_maskload_ps(s + j, m), total);
    _mm256_maskstore_ps(prob + j, m, p);
    _mm256_maskstore_ps(masked + j, m, mask ? _mm256_mul_ps(p, _mm256_maskload_ps(mask + j, m)) : p);
  }
}

}  // namespace avx2
#else
namespace avx2 {
void gemm(const float*, int64_t, const float*, int64_t, int, int, float*, int64_t, int64_t) {
  MISO_CHECK(false, "avx2::gemm: not an x86-64 build");
}
void gelu(float*, const float*, int64_t) { MISO_CHECK(false, "avx2::gelu: not an x86-64 build"); }
void layernorm_rows(float*, float*, float*, const float*, const float*, int64_t, int) {
  MISO_CHECK(false, "avx2::layernorm_rows: not an x86-64 build");
}
void pack_transposed(const float*, int, int, float*, int) { MISO_CHECK(false, "avx2::pack_transposed: not an x86-64 build"); }
void softmax_row(float*, int, float, float*, float*, const float*) { MISO_CHECK(false, "avx2::softmax_row: not an x86-64 build"); }
}  // namespace avx2
#endif

}  // namespace miso::nn
