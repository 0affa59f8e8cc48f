// The float forward's kernels in AVX2 + FMA (products, the weights' repack, GELU, LayerNorm, the
// softmax row), chosen at run time (issue #15: the baseline build targets x86-64 with SSE2 only, one
// core of the 2-core VM peaks at ~18 GFLOP/s there).
//
// Which set runs is decided once per process: AVX2 + FMA where the CPU has both, else the generic
// (SSE2) code of layers.cpp; MISO_CPU_KERNELS=generic|avx2 overrides it (avx2 on a CPU without it is
// an error), set_cpu_kernels too (tests, benchmarks). The two sets round differently (a fused
// multiply-add, GELU's erf), so the forward's bits depend on the set; within one set every contract
// of layers.cpp holds (batch invariance: each element is the same lane operations wherever its row is).
// Double precision always runs the generic code (the finite-difference checks use it).
#pragma once

#include <cstdint>

namespace miso::nn {

enum class CpuKernels { Generic, Avx2Fma };

//! The set the float forward runs (decided on first use: MISO_CPU_KERNELS, else the CPU's features).
CpuKernels cpu_kernels();
//! Use `k` from now on; throws miso::Error for Avx2Fma on a CPU without AVX2 and FMA.
void set_cpu_kernels(CpuKernels k);
bool cpu_has_avx2_fma();
//! The set a value of MISO_CPU_KERNELS names (nullptr, "" or "auto": the CPU's best); throws
//! miso::Error naming the variable for anything else, or for avx2 on a CPU without it.
CpuKernels cpu_kernels_from(const char* value);
const char* cpu_kernels_name(CpuKernels k);

//! Output columns of the float products are padded to whole 8-float vectors.
constexpr int kFloatPad = 8;

namespace avx2 {
//! C (rows, pad8(cols)) = A (rows, depth) B (depth, pad8(cols)), row strides lda, ldb, ldc; B and C
//! padded to whole 8-float vectors. Every element is acc = fma(a_k, b_k, acc) for k = 0..depth-1
//! from 0, in one lane, whatever `rows` and the element's place.
void gemm(const float* a, int64_t lda, const float* b, int64_t ldb, int depth, int cols, float* c, int64_t ldc, int64_t rows);
//! out[i] = 0.5 x (1 + erf(x / sqrt 2)) with an erfc of relative error ~1e-7 (NaN stays NaN); every
//! element through the same lane operations (the tail through a masked vector, not scalar code).
void gelu(float* out, const float* inp, int64_t n);
//! wt (IC, ldwt) = w (OC, IC) transposed: wt[k * ldwt + o] = w[o * IC + k] for o < OC (8 x 8 blocks through
//! vector transposes, the edges element by element); columns OC..ldwt-1 of wt are not written.
void pack_transposed(const float* w, int OC, int IC, float* wt, int ldwt);
//! LayerNorm (no bias, eps 1e-5) of `rows` rows of C: layers.hpp's layernorm_forward, its sums in 8 lanes.
void layernorm_rows(float* out, float* mean, float* rstd, const float* inp, const float* w, int64_t rows, int C);
//! One attention row: s (T scores) *= scale, prob = softmax(s) (s receives exp(s - max)), masked =
//! prob * mask (mask nullptr: prob). Sums in 8 lanes, exp by exp_ps (relative error ~1e-7).
void softmax_row(float* s, int T, float scale, float* prob, float* masked, const float* mask);
}  // namespace avx2

}  // namespace miso::nn
