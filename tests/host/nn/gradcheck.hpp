// Central-difference gradient checks in double (STYLE.md §4: h = 1e-6, relative tolerance 1e-6).
#pragma once

#include <cmath>
#include <functional>
#include <random>
#include <vector>

namespace miso::test {

inline std::vector<double> random_vec(size_t n, std::mt19937_64& rng, double lo = -1, double hi = 1) {
  std::uniform_real_distribution<double> d(lo, hi);
  std::vector<double> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

//! d f / d x[i] by central differences, for every i (x is restored).
inline std::vector<double> numeric_gradient(const std::function<double()>& f, std::vector<double>& x, double h = 1e-6) {
  std::vector<double> g(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double x0 = x[i];
    x[i] = x0 + h;
    const double fp = f();
    x[i] = x0 - h;
    const double fm = f();
    x[i] = x0;
    g[i] = (fp - fm) / (2 * h);
  }
  return g;
}

//! The relative error the tests bound by 1e-6: ||a - n||_2 / ||n||_2 over a whole gradient.
inline double max_rel_error(const std::vector<double>& a, const std::vector<double>& n) {
  double num = 0, den = 0;
  for (size_t i = 0; i < a.size(); ++i) { num += (a[i] - n[i]) * (a[i] - n[i]); den += n[i] * n[i]; }
  return den > 0 ? std::sqrt(num / den) : std::sqrt(num);
}

//! Largest |a - n| / max(|n|, floor) entry by entry.
inline double max_entry_rel_error(const std::vector<double>& a, const std::vector<double>& n, double floor = 1e-3) {
  double e = 0;
  for (size_t i = 0; i < a.size(); ++i) e = std::max(e, std::fabs(a[i] - n[i]) / std::max(std::fabs(n[i]), floor));
  return e;
}

}  // namespace miso::test
