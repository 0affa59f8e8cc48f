// Device-side pieces every GPU solver shares: tiny row-major matrix products, the rollout that
// defines a candidate's cost (kernels/solvers/rollout.hpp, the function host::rollout is), the
// device wall clock, and the POD views the kernels receive by value.
// nvcc only.
#pragma once

#include <stdint.h>

#include "kernels/common/math.hpp"
#include "kernels/solvers/rollout.hpp"

#ifndef MISO_DEV
#define MISO_DEV __device__ __forceinline__
#endif

namespace miso::cuda::dev {

//! out (R,C) = a (R,I) b (I,C); row-major; out must not alias a or b.
template <int R, int I, int C, class S>
MISO_DEV void mm(const S* a, const S* b, S* out) {
#pragma unroll
  for (int r = 0; r < R; ++r)
#pragma unroll
    for (int c = 0; c < C; ++c) {
      S s = S(0);
#pragma unroll
      for (int i = 0; i < I; ++i) s += a[r * I + i] * b[i * C + c];
      out[r * C + c] = s;
    }
}
//! out (R,C) = a^T b with a (I,R), b (I,C).
template <int R, int I, int C, class S>
MISO_DEV void mtm(const S* a, const S* b, S* out) {
#pragma unroll
  for (int r = 0; r < R; ++r)
#pragma unroll
    for (int c = 0; c < C; ++c) {
      S s = S(0);
#pragma unroll
      for (int i = 0; i < I; ++i) s += a[i * R + r] * b[i * C + c];
      out[r * C + c] = s;
    }
}
//! out (R) = a (R,C) v (C).
template <int R, int C, class S>
MISO_DEV void mv(const S* a, const S* v, S* out) {
#pragma unroll
  for (int r = 0; r < R; ++r) {
    S s = S(0);
#pragma unroll
    for (int c = 0; c < C; ++c) s += a[r * C + c] * v[c];
    out[r] = s;
  }
}
//! out (C) = a^T v with a (R,C), v (R).
template <int R, int C, class S>
MISO_DEV void mtv(const S* a, const S* v, S* out) {
#pragma unroll
  for (int c = 0; c < C; ++c) {
    S s = S(0);
#pragma unroll
    for (int r = 0; r < R; ++r) s += a[r * C + c] * v[r];
    out[c] = s;
  }
}

//! X (N,C) = M^-1 Bm for a small N x N system: Gaussian elimination with partial pivoting (as
//! Eigen's partialPivLu, up to rounding). M and Bm are overwritten.
template <int N, int C, class S>
MISO_DEV void lu_solve(S* M, S* Bm, S* X) {
#pragma unroll
  for (int col = 0; col < N; ++col) {
    int piv = col;
    S best = km::abs(M[col * N + col]);
#pragma unroll
    for (int r = col + 1; r < N; ++r)
      if (km::abs(M[r * N + col]) > best) { best = km::abs(M[r * N + col]); piv = r; }
    if (piv != col) {
#pragma unroll
      for (int j = 0; j < N; ++j) { const S t = M[col * N + j]; M[col * N + j] = M[piv * N + j]; M[piv * N + j] = t; }
#pragma unroll
      for (int j = 0; j < C; ++j) { const S t = Bm[col * C + j]; Bm[col * C + j] = Bm[piv * C + j]; Bm[piv * C + j] = t; }
    }
#pragma unroll
    for (int r = col + 1; r < N; ++r) {
      const S f = M[r * N + col] / M[col * N + col];
#pragma unroll
      for (int j = col; j < N; ++j) M[r * N + j] -= f * M[col * N + j];
#pragma unroll
      for (int j = 0; j < C; ++j) Bm[r * C + j] -= f * Bm[col * C + j];
    }
  }
#pragma unroll
  for (int r = N - 1; r >= 0; --r)
#pragma unroll
    for (int j = 0; j < C; ++j) {
      S s = Bm[r * C + j];
#pragma unroll
      for (int c = r + 1; c < N; ++c) s -= M[r * N + c] * X[c * C + j];
      X[r * C + j] = s / M[r * N + r];
    }
}

//! Explicit inverse of a small N x N matrix (iLQR's M^-1, as Eigen's inverse(): cofactors for
//! N <= 2, elimination above).
template <int N, class S>
MISO_DEV void inverse(const S* M, S* out) {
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

//! Device wall clock in ns (%globaltimer); a deadline is read after each full iteration.
MISO_DEV uint64_t globaltimer_ns() {
  uint64_t t = 0;
#if defined(__CUDA_ARCH__)
  asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t));
#endif
  return t;
}
struct Deadline {
  uint64_t at = 0;
  bool active = false;
  MISO_DEV static Deadline after_ns(uint64_t ns) {
    Deadline d;
    if (ns > 0) { d.active = true; d.at = globaltimer_ns() + ns; }
    return d;
  }
  MISO_DEV bool passed() const { return active && globaltimer_ns() >= at; }
};

//! host::rollout and all_finite on the device: the same functions (kernels/solvers/rollout.hpp).
using ::miso::contract::all_finite;
using ::miso::contract::rollout;

}  // namespace miso::cuda::dev
