// Forward-mode dual numbers: Dual<S, N> carries a value and N directional derivatives. A task's
// templated step() evaluated on Dual gives exact Jacobians with no hand-written derivative, on host
// and device (kernels/common/jacobian.hpp does the seeding).
#pragma once

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"

namespace miso {

template <class S, int N>
struct Dual {
  S v;
  S d[N];
  MISO_HD Dual() : v(0) { for (int i = 0; i < N; ++i) d[i] = S(0); }
  MISO_HD Dual(double value) : v(static_cast<S>(value)) { for (int i = 0; i < N; ++i) d[i] = S(0); }  // NOLINT: constants lift implicitly
  MISO_HD Dual(float value) : v(static_cast<S>(value)) { for (int i = 0; i < N; ++i) d[i] = S(0); }   // NOLINT
  MISO_HD Dual(int value) : v(static_cast<S>(value)) { for (int i = 0; i < N; ++i) d[i] = S(0); }     // NOLINT
};

template <class S, int N>
MISO_HD Dual<S, N> operator+(const Dual<S, N>& a, const Dual<S, N>& b) {
  Dual<S, N> r; r.v = a.v + b.v; for (int i = 0; i < N; ++i) r.d[i] = a.d[i] + b.d[i]; return r;
}
template <class S, int N>
MISO_HD Dual<S, N> operator-(const Dual<S, N>& a, const Dual<S, N>& b) {
  Dual<S, N> r; r.v = a.v - b.v; for (int i = 0; i < N; ++i) r.d[i] = a.d[i] - b.d[i]; return r;
}
template <class S, int N>
MISO_HD Dual<S, N> operator-(const Dual<S, N>& a) {
  Dual<S, N> r; r.v = -a.v; for (int i = 0; i < N; ++i) r.d[i] = -a.d[i]; return r;
}
template <class S, int N>
MISO_HD Dual<S, N> operator*(const Dual<S, N>& a, const Dual<S, N>& b) {
  Dual<S, N> r; r.v = a.v * b.v; for (int i = 0; i < N; ++i) r.d[i] = a.d[i] * b.v + a.v * b.d[i]; return r;
}
template <class S, int N>
MISO_HD Dual<S, N> operator/(const Dual<S, N>& a, const Dual<S, N>& b) {
  Dual<S, N> r; r.v = a.v / b.v;
  for (int i = 0; i < N; ++i) r.d[i] = (a.d[i] * b.v - a.v * b.d[i]) / (b.v * b.v);
  return r;
}
template <class S, int N> MISO_HD Dual<S, N>& operator+=(Dual<S, N>& a, const Dual<S, N>& b) { a = a + b; return a; }
template <class S, int N> MISO_HD Dual<S, N>& operator-=(Dual<S, N>& a, const Dual<S, N>& b) { a = a - b; return a; }
template <class S, int N> MISO_HD Dual<S, N>& operator*=(Dual<S, N>& a, const Dual<S, N>& b) { a = a * b; return a; }

// Mixed arithmetic with plain constants.
#define MISO_DUAL_MIXED(op)                                                                     \
  template <class S, int N> MISO_HD Dual<S, N> operator op(const Dual<S, N>& a, double b) { return a op Dual<S, N>(b); } \
  template <class S, int N> MISO_HD Dual<S, N> operator op(double a, const Dual<S, N>& b) { return Dual<S, N>(a) op b; }
MISO_DUAL_MIXED(+)
MISO_DUAL_MIXED(-)
MISO_DUAL_MIXED(*)
MISO_DUAL_MIXED(/)
#undef MISO_DUAL_MIXED

namespace km {
template <class S, int N> MISO_HD S value(const Dual<S, N>& a) { return a.v; }

// f(a) with f(a.v) = fv and f'(a.v) = df.
template <class S, int N>
MISO_HD Dual<S, N> chain(const Dual<S, N>& a, S fv, S df) {
  Dual<S, N> r; r.v = fv; for (int i = 0; i < N; ++i) r.d[i] = df * a.d[i]; return r;
}
template <class S, int N> MISO_HD Dual<S, N> sin(const Dual<S, N>& a) { return chain(a, sin(a.v), cos(a.v)); }
template <class S, int N> MISO_HD Dual<S, N> cos(const Dual<S, N>& a) { return chain(a, cos(a.v), -sin(a.v)); }
template <class S, int N> MISO_HD Dual<S, N> tan(const Dual<S, N>& a) {
  const S t = tan(a.v); return chain(a, t, S(1) + t * t);
}
template <class S, int N> MISO_HD Dual<S, N> sqrt(const Dual<S, N>& a) {
  const S s = sqrt(a.v); return chain(a, s, S(0.5) / s);
}
template <class S, int N> MISO_HD Dual<S, N> exp(const Dual<S, N>& a) { const S e = exp(a.v); return chain(a, e, e); }
template <class S, int N> MISO_HD Dual<S, N> abs(const Dual<S, N>& a) { return a.v < S(0) ? -a : a; }
template <class S, int N> MISO_HD bool isfinite(const Dual<S, N>& a) { return isfinite(a.v); }
}  // namespace km

//! Widened arithmetic type: float steps that the reference computes in float64 use Wide<float> = double.
template <class S> struct WideOf { using type = S; };
template <> struct WideOf<float> { using type = double; };
template <class S> using Wide = typename WideOf<S>::type;

}  // namespace miso
