// The violation a CostPlusViolation selection adds (J + beta * violation), one definition for the CPU
// and the GPU: the distance of the controls outside the task's control box, summed, plus the task's
// own constraint violation where it defines one (the optional member of the task concept,
// kernels/tasks/task_concept.hpp), e.g. penetration into obstacles.
#pragma once

#include "kernels/common/hd.hpp"

namespace miso {

namespace detail {
// Detects `Task::constraint_violation<S>(params, x, u, ref)` without requiring it.
template <class Task, class S, class = void>
struct has_constraint_violation {
  static constexpr bool value = false;
};
template <class T>
T declval_hd();  // unevaluated only
template <class Task, class S>
struct has_constraint_violation<Task, S,
                                decltype(void(Task::template constraint_violation<S>(
                                    declval_hd<const typename Task::Params&>(), declval_hd<const S*>(),
                                    declval_hd<const S*>(), declval_hd<const S*>())))> {
  static constexpr bool value = true;
};
}  // namespace detail

template <class Task, class S>
constexpr bool has_constraint_violation_v = detail::has_constraint_violation<Task, S>::value;

//! u (H, NU) controls, x (H+1, NX) their states, ref (H+1, NX) the problem's reference.
template <class Task, class S>
MISO_HD double selection_violation(const typename Task::Params& p, const S* u, const S* x, const S* ref) {
  S lb[Task::NU], ub[Task::NU];
  Task::template control_bounds<S>(p, lb, ub);
  double v = 0;
  for (int t = 0; t < Task::H; ++t)
    for (int j = 0; j < Task::NU; ++j) {
      const double uj = static_cast<double>(u[t * Task::NU + j]);
      const double over = uj - static_cast<double>(ub[j]), under = static_cast<double>(lb[j]) - uj;
      v += (over > 0 ? over : 0.0) + (under > 0 ? under : 0.0);
    }
  if constexpr (has_constraint_violation_v<Task, S>) v += static_cast<double>(Task::template constraint_violation<S>(p, x, u, ref));
  (void)x;
  (void)ref;
  return v;
}

}  // namespace miso
