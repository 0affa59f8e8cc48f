// Lanes<W>: W floats that take part in one scalar algorithm side by side, one per candidate, so a
// solver written once on a scalar type S (kernels/solvers/ilqr.hpp) runs W candidates per pass with
// SIMD. Each lane computes exactly what the float code computes, operation for operation: + - * /
// are IEEE single operations (no contraction: the host builds with -ffp-contract=off), a constant
// is converted to float exactly where S(c) converts it, and the functions below do per lane what
// km::'s float overloads do (the transcendental ones call them lane by lane). So a lane's bits equal
// the float solve's. Comparisons are not defined: code that branches on a value does not compile
// with Lanes, and must say it by km::select-style helpers (km::floor_magnitude) instead.
// Host only (GCC/Clang vector extensions); nvcc never sees it.
#pragma once

#if !defined(__CUDACC__) && (defined(__GNUC__) || defined(__clang__))
#define MISO_HAS_LANES 1

#include <math.h>

#include <cstdint>
#include <type_traits>

namespace miso::km {

// The vector types per width (spelled out: g++ ignores vector_size on a typedef that depends on W).
template <int W> struct LaneVectors;
#define MISO_LANE_VECTORS(W)                                                      \
  template <> struct LaneVectors<W> {                                            \
    typedef float F __attribute__((vector_size(4 * W)));                         \
    typedef std::int32_t FMask __attribute__((vector_size(4 * W)));              \
    typedef double D __attribute__((vector_size(8 * W)));                        \
    typedef std::int64_t DMask __attribute__((vector_size(8 * W)));              \
  };
MISO_LANE_VECTORS(4)
MISO_LANE_VECTORS(8)
MISO_LANE_VECTORS(16)
#undef MISO_LANE_VECTORS

template <int W>
struct Lanes {
  typedef typename LaneVectors<W>::F V;
  typedef typename LaneVectors<W>::FMask M;  // a comparison's lane masks (0 / -1)
  V v;

  Lanes() = default;
  //! Every lane the constant c as float: what S(c) is for S = float.
  template <class T, class = std::enable_if_t<std::is_arithmetic_v<T>>>
  explicit Lanes(T c) : v(static_cast<float>(c) - V{}) {}  // c - 0 keeps -0 (0 + c would not)
  static Lanes of(V x) { Lanes r; r.v = x; return r; }

  float operator[](int i) const { return v[i]; }
  void set(int i, float x) { v[i] = x; }

  Lanes& operator+=(const Lanes& b) { v += b.v; return *this; }
  Lanes& operator-=(const Lanes& b) { v -= b.v; return *this; }
  Lanes& operator*=(const Lanes& b) { v *= b.v; return *this; }
  Lanes& operator/=(const Lanes& b) { v /= b.v; return *this; }
};

template <int W> inline Lanes<W> operator+(const Lanes<W>& a, const Lanes<W>& b) { return Lanes<W>::of(a.v + b.v); }
template <int W> inline Lanes<W> operator-(const Lanes<W>& a, const Lanes<W>& b) { return Lanes<W>::of(a.v - b.v); }
template <int W> inline Lanes<W> operator*(const Lanes<W>& a, const Lanes<W>& b) { return Lanes<W>::of(a.v * b.v); }
template <int W> inline Lanes<W> operator/(const Lanes<W>& a, const Lanes<W>& b) { return Lanes<W>::of(a.v / b.v); }
template <int W> inline Lanes<W> operator-(const Lanes<W>& a) { return Lanes<W>::of(-a.v); }

//! Per lane: m ? a : b (m from a vector comparison: all bits set where true).
template <int W>
inline Lanes<W> select(typename Lanes<W>::M m, const Lanes<W>& a, const Lanes<W>& b) {
  return Lanes<W>::of(m ? a.v : b.v);
}

//! Apply a float function lane by lane (the transcendental ones: the same libm call per lane).
template <int W, class F>
inline Lanes<W> per_lane(const Lanes<W>& a, F f) {
  Lanes<W> r;
  for (int i = 0; i < W; ++i) r.v[i] = f(a.v[i]);
  return r;
}

template <int W> inline Lanes<W> sin(const Lanes<W>& a) { return per_lane(a, [](float x) { return ::sinf(x); }); }
template <int W> inline Lanes<W> cos(const Lanes<W>& a) { return per_lane(a, [](float x) { return ::cosf(x); }); }
template <int W> inline Lanes<W> tan(const Lanes<W>& a) { return per_lane(a, [](float x) { return ::tanf(x); }); }
template <int W> inline Lanes<W> exp(const Lanes<W>& a) { return per_lane(a, [](float x) { return ::expf(x); }); }
template <int W> inline Lanes<W> sqrt(const Lanes<W>& a) { return per_lane(a, [](float x) { return ::sqrtf(x); }); }
template <int W> inline Lanes<W> floor(const Lanes<W>& a) { return per_lane(a, [](float x) { return ::floorf(x); }); }
template <int W>
inline Lanes<W> abs(const Lanes<W>& a) {
  using M = typename Lanes<W>::M;
  typename Lanes<W>::V r = a.v;
  M bits;
  __builtin_memcpy(&bits, &r, sizeof(r));
  bits &= M{} + 0x7fffffff;
  __builtin_memcpy(&r, &bits, sizeof(r));
  return Lanes<W>::of(r);
}

//! km::clamp's float rule per lane: below lo -> float(lo), above hi -> float(hi), else x (NaN stays).
//! Comparing the float x with the float-rounded bound decides as comparing it with the double
//! bound does wherever the result differs in value (the bound's rounding is what is returned).
template <int W>
inline Lanes<W> clamp(const Lanes<W>& x, double lo, double hi) {
  const Lanes<W> l(lo), h(hi);
  Lanes<W> r = select<W>(x.v < l.v, l, x);
  return select<W>(x.v > h.v, h, r);
}

//! km::wrap_angle per lane, with its double-precision shift: ((a + pi) mod 2 pi) - pi, floored.
template <int W>
inline Lanes<W> wrap_angle(const Lanes<W>& a) {
  constexpr double pi = 3.14159265358979323846, two_pi = 2.0 * pi;
  typedef typename LaneVectors<W>::D D;
  typedef typename LaneVectors<W>::DMask DM;
  D ad = __builtin_convertvector(a.v, D);
  D k = (ad + pi) / two_pi;
  for (int i = 0; i < W; ++i) k[i] = ::floor(k[i]);
  Lanes<W> r = a - Lanes<W>::of(__builtin_convertvector(k * two_pi, typename Lanes<W>::V));
  // The rounding edges, compared in double as the float code compares value(r) with kPi.
  const D rd = __builtin_convertvector(r.v, D);
  const DM hi = rd >= pi;
  r = select<W>(__builtin_convertvector(hi, typename Lanes<W>::M), r - Lanes<W>(two_pi), r);
  const D rd2 = __builtin_convertvector(r.v, D);
  const DM lo = rd2 < -pi;
  return select<W>(__builtin_convertvector(lo, typename Lanes<W>::M), r + Lanes<W>(two_pi), r);
}

//! |v| <= m -> (v >= 0 ? m : -m), else v: floor a magnitude away from zero, per lane.
template <int W>
inline Lanes<W> floor_magnitude(const Lanes<W>& v, double m) {
  const Lanes<W> mf(m), zero(0);
  const Lanes<W> floored = select<W>(v.v >= zero.v, mf, -mf);
  return select<W>(abs(v).v <= mf.v, floored, v);
}

}  // namespace miso::km

#endif
