// Random candidates for solver tests: uniform over each control's box widened by `widen` around its
// centre (1: the box itself; the default 1.2 puts some outside, so the clamps act).
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "miso/task_registry.hpp"
#include "miso/tasks.hpp"

namespace miso::test {

template <class S>
std::vector<S> random_candidates(const std::string& task, int B, int K, std::uint64_t seed, double widen = 1.2) {
  const TaskShape sh = task_shape(task);
  std::vector<double> lb(sh.nu), ub(sh.nu);
  with_builtin_task(task, [&](auto t) {
    using T = decltype(t);
    T::template control_bounds<double>(typename T::Params{}, lb.data(), ub.data());
  });
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> d(-0.5 * widen, 0.5 * widen);
  std::vector<S> c(static_cast<size_t>(B) * K * sh.horizon * sh.nu);
  for (size_t i = 0; i < c.size(); ++i) {
    const int j = static_cast<int>(i % sh.nu);
    c[i] = S(0.5 * (lb[j] + ub[j]) + (ub[j] - lb[j]) * d(g));
  }
  return c;
}

}  // namespace miso::test
