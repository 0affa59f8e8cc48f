// Exact dynamics Jacobians by forward-mode duals through a task's templated step(): the default for
// tasks without analytic derivatives, and the check for those with them.
#pragma once

#include "kernels/common/dual.hpp"
#include "kernels/common/hd.hpp"

namespace miso {

//! A = d step / d x (nx*nx row-major), B = d step / d u (nx*nu row-major), evaluated at (x, u).
template <class Task, class S>
MISO_HD void dual_step_jacobians(const typename Task::Params& p, const S* x /*(NX)*/, const S* u /*(NU)*/,
                                 S* A /*(NX,NX)*/, S* B /*(NX,NU)*/) {
  constexpr int NX = Task::NX, NU = Task::NU, N = NX + NU;
  using D = Dual<S, N>;
  D xd[NX], ud[NU], xn[NX];
  for (int i = 0; i < NX; ++i) { xd[i] = D(0.0); xd[i].v = x[i]; xd[i].d[i] = S(1); }
  for (int j = 0; j < NU; ++j) { ud[j] = D(0.0); ud[j].v = u[j]; ud[j].d[NX + j] = S(1); }
  Task::template step<D>(p, xd, ud, xn, static_cast<D*>(nullptr));
  for (int i = 0; i < NX; ++i) {
    for (int j = 0; j < NX; ++j) A[i * NX + j] = xn[i].d[j];
    for (int j = 0; j < NU; ++j) B[i * NU + j] = xn[i].d[NX + j];
  }
}

}  // namespace miso
