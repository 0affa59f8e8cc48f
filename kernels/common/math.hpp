// Scalar math for kernels/: one spelling of sin/cos/... for float, double and the forward-mode
// Dual type (kernels/common/dual.hpp), on host and device alike. Comparisons use values only.
#pragma once

#include <math.h>

#include "kernels/common/hd.hpp"

namespace miso {
template <class S, int N> struct Dual;  // kernels/common/dual.hpp
}

namespace miso::km {

constexpr double kPi = 3.14159265358979323846;

MISO_HD float sin(float a) { return ::sinf(a); }
MISO_HD double sin(double a) { return ::sin(a); }
MISO_HD float cos(float a) { return ::cosf(a); }
MISO_HD double cos(double a) { return ::cos(a); }
MISO_HD float tan(float a) { return ::tanf(a); }
MISO_HD double tan(double a) { return ::tan(a); }
MISO_HD float sqrt(float a) { return ::sqrtf(a); }
MISO_HD double sqrt(double a) { return ::sqrt(a); }
MISO_HD float exp(float a) { return ::expf(a); }
MISO_HD double exp(double a) { return ::exp(a); }
MISO_HD float floor(float a) { return ::floorf(a); }
MISO_HD double floor(double a) { return ::floor(a); }
MISO_HD float abs(float a) { return ::fabsf(a); }
MISO_HD double abs(double a) { return ::fabs(a); }
MISO_HD bool isfinite(float a) { return ::isfinite(a); }
MISO_HD bool isfinite(double a) { return ::isfinite(a); }

//! The value of a scalar (the identity for float/double; Dual overloads return the primal).
MISO_HD float value(float a) { return a; }
MISO_HD double value(double a) { return a; }
template <class S, int N> MISO_HD S value(const Dual<S, N>& a);  // defined in dual.hpp

template <class S>
MISO_HD S clamp(S x, double lo, double hi) {
  // Branches on the value, so a Dual gets slope 0 outside the box (as autograd through clamp does).
  if (value(x) < lo) return S(lo);
  if (value(x) > hi) return S(hi);
  return x;
}

template <class S>
MISO_HD S min_s(S a, S b) { return value(b) < value(a) ? b : a; }
template <class S>
MISO_HD S max_s(S a, S b) { return value(a) < value(b) ? b : a; }

//! Wrap an angle into [-pi, pi) as ((a + pi) mod 2 pi) - pi with a floored modulo (Python/torch
//! semantics). The shift is a constant, so the slope is 1 everywhere.
template <class S>
MISO_HD S wrap_angle(S a) {
  const double two_pi = 2.0 * kPi;
  const double k = ::floor((static_cast<double>(value(a)) + kPi) / two_pi);
  S r = a - S(k * two_pi);
  // Guard the rounding edge where the floored shift lands exactly on +pi.
  if (value(r) >= kPi) r = r - S(two_pi);
  if (value(r) < -kPi) r = r + S(two_pi);
  return r;
}

//! |v| <= m -> (v >= 0 ? m : -m), else v: keeps a magnitude away from zero (in S, as written).
template <class S>
MISO_HD S floor_magnitude(S v, double m) {
  if (km::abs(v) <= S(m)) v = v >= S(0) ? S(m) : S(-m);
  return v;
}

}  // namespace miso::km

// Lanes<W> (host): the overloads above for W candidates side by side, declared before any kernel
// template that calls km:: so that those templates see them.
#include "kernels/common/lanes.hpp"
