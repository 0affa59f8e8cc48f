// One tolerance rule for every comparison: |a - e| <= abs + rel * |e|. NaN or Inf in either side fails
// first; the report names the worst index and the first mismatches.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <vector>

namespace miso::test {

struct Tol {
  double abs = 0;
  double rel = 0;
};

template <class A, class E>
::testing::AssertionResult allclose(const A* a, const E* e, size_t n, Tol tol) {
  std::ostringstream bad;
  size_t n_bad = 0, worst = 0;
  double worst_excess = -1;
  for (size_t i = 0; i < n; ++i) {
    const double ai = static_cast<double>(a[i]), ei = static_cast<double>(e[i]);
    if (!std::isfinite(ai) || !std::isfinite(ei))
      return ::testing::AssertionFailure() << "non-finite value at index " << i << ": got " << ai << ", expected " << ei;
    const double err = std::fabs(ai - ei), lim = tol.abs + tol.rel * std::fabs(ei);
    if (err > lim) {
      if (n_bad < 5) bad << "\n  [" << i << "] got " << ai << " expected " << ei << " (|diff| " << err << " > " << lim << ")";
      ++n_bad;
      if (err - lim > worst_excess) { worst_excess = err - lim; worst = i; }
    }
  }
  if (n_bad == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << n_bad << " of " << n << " values differ beyond abs " << tol.abs << " + rel "
                                       << tol.rel << "; worst at index " << worst << bad.str();
}

template <class A, class E>
::testing::AssertionResult allclose(const std::vector<A>& a, const std::vector<E>& e, Tol tol) {
  if (a.size() != e.size())
    return ::testing::AssertionFailure() << "size mismatch: got " << a.size() << ", expected " << e.size();
  return allclose(a.data(), e.data(), a.size(), tol);
}

}  // namespace miso::test

#define EXPECT_ALLCLOSE(a, e, tol) EXPECT_TRUE(::miso::test::allclose(a, e, tol))
#define ASSERT_ALLCLOSE(a, e, tol) ASSERT_TRUE(::miso::test::allclose(a, e, tol))
