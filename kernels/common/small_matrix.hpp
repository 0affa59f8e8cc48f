// Tiny row-major matrix products and a small explicit inverse on plain arrays, fully unrolled for
// compile-time sizes: the arithmetic of the iLQR / box-DDP Riccati steps on both backends (the CPU
// reference and the GPU thread kernels call these very functions, so their sums run in one order).
// Fixed-size Eigen products of odd sizes (5 x 5) are not unrolled by g++ and cost ~3x more here.
#pragma once

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"

#if defined(__CUDACC__)
#define MISO_UNROLL _Pragma("unroll")
#else
#define MISO_UNROLL
#endif

namespace miso::km {

//! out (R,C) = a (R,I) b (I,C); row-major; out must not alias a or b.
template <int R, int I, int C, class S>
MISO_HD void mm(const S* a, const S* b, S* out) {
MISO_UNROLL
  for (int r = 0; r < R; ++r)
MISO_UNROLL
    for (int c = 0; c < C; ++c) {
      S s = S(0);
MISO_UNROLL
      for (int i = 0; i < I; ++i) s += a[r * I + i] * b[i * C + c];
      out[r * C + c] = s;
    }
}
//! out (R,C) = a^T b with a (I,R), b (I,C).
template <int R, int I, int C, class S>
MISO_HD void mtm(const S* a, const S* b, S* out) {
MISO_UNROLL
  for (int r = 0; r < R; ++r)
MISO_UNROLL
    for (int c = 0; c < C; ++c) {
      S s = S(0);
MISO_UNROLL
      for (int i = 0; i < I; ++i) s += a[i * R + r] * b[i * C + c];
      out[r * C + c] = s;
    }
}
//! out (R) = a (R,C) v (C).
template <int R, int C, class S>
MISO_HD void mv(const S* a, const S* v, S* out) {
MISO_UNROLL
  for (int r = 0; r < R; ++r) {
    S s = S(0);
MISO_UNROLL
    for (int c = 0; c < C; ++c) s += a[r * C + c] * v[c];
    out[r] = s;
  }
}
//! out (C) = a^T v with a (R,C), v (R).
template <int R, int C, class S>
MISO_HD void mtv(const S* a, const S* v, S* out) {
MISO_UNROLL
  for (int c = 0; c < C; ++c) {
    S s = S(0);
MISO_UNROLL
    for (int r = 0; r < R; ++r) s += a[r * C + c] * v[r];
    out[c] = s;
  }
}

//! X (N,C) = M^-1 Bm for a small N x N system: Gaussian elimination with partial pivoting (as
//! Eigen's partialPivLu, up to rounding). M and Bm are overwritten.
template <int N, int C, class S>
MISO_HD void lu_solve(S* M, S* Bm, S* X) {
MISO_UNROLL
  for (int col = 0; col < N; ++col) {
    int piv = col;
    S best = km::abs(M[col * N + col]);
MISO_UNROLL
    for (int r = col + 1; r < N; ++r)
      if (km::abs(M[r * N + col]) > best) { best = km::abs(M[r * N + col]); piv = r; }
    if (piv != col) {
MISO_UNROLL
      for (int j = 0; j < N; ++j) { const S t = M[col * N + j]; M[col * N + j] = M[piv * N + j]; M[piv * N + j] = t; }
MISO_UNROLL
      for (int j = 0; j < C; ++j) { const S t = Bm[col * C + j]; Bm[col * C + j] = Bm[piv * C + j]; Bm[piv * C + j] = t; }
    }
MISO_UNROLL
    for (int r = col + 1; r < N; ++r) {
      const S f = M[r * N + col] / M[col * N + col];
MISO_UNROLL
      for (int j = col; j < N; ++j) M[r * N + j] -= f * M[col * N + j];
MISO_UNROLL
      for (int j = 0; j < C; ++j) Bm[r * C + j] -= f * Bm[col * C + j];
    }
  }
MISO_UNROLL
  for (int r = N - 1; r >= 0; --r)
MISO_UNROLL
    for (int j = 0; j < C; ++j) {
      S s = Bm[r * C + j];
MISO_UNROLL
      for (int c = r + 1; c < N; ++c) s -= M[r * N + c] * X[c * C + j];
      X[r * C + j] = s / M[r * N + r];
    }
}

//! Explicit inverse of a small N x N matrix (iLQR's M^-1, as Eigen's inverse(): cofactors for
//! N <= 2, elimination above).
template <int N, class S>
MISO_HD void inverse(const S* M, S* out) {
  if constexpr (N == 1) {
    out[0] = S(1) / M[0];
  } else if constexpr (N == 2) {
    const S det = M[0] * M[3] - M[1] * M[2];
    const S inv = S(1) / det;
    out[0] = M[3] * inv; out[1] = -M[1] * inv; out[2] = -M[2] * inv; out[3] = M[0] * inv;
  } else {
    S A[N * N], I[N * N];
    for (int i = 0; i < N * N; ++i) { A[i] = M[i]; I[i] = (i / N == i % N) ? S(1) : S(0); }
    lu_solve<N, N, S>(A, I, out);
  }
}

}  // namespace miso::km

#undef MISO_UNROLL
