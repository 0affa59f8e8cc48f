// Box-DDP's line search and acceptance after a backward pass, written once for the CPU solver
// (miso/solvers/boxddp.hpp) and both GPU kernels (cuda/solvers/boxddp.cuh, a thread and a warp per
// candidate), the paper's box-DDP term for term.
#pragma once

#include "kernels/common/hd.hpp"
#include "kernels/common/math.hpp"

namespace miso::contract {

/*! Trials at alpha = 1, linesearch_decay, ... while the cost went up, at most max_linesearch_iter;
 forward(alpha) runs one forward pass into xn ((H+1),NX), un (H,NU) and returns its cost J'. The last
 trial becomes the current iterate (xs, us, J); it becomes the best (x, u, best) too where
 J' <= best + best_cost_eps, which resets n_not_improved (counted up otherwise). Returns whether to
 stop: the first trial's control step has norm < eps, or more than not_improved_lim iterations
 brought no new best. Opt: any options type with these fields (the host's BoxDdpOptions, the
 device's BoxDdpOpt). */
template <int NX, int NU, int H, class S, class Opt, class Forward>
MISO_HD bool boxddp_line_search(const Opt& opt, Forward&& forward, S* xs, S* us, const S* xn, const S* un, S& J, S* x,
                                S* u, S& best, int& n_not_improved) {
  S alpha = S(1), Jn = S(0), full_du_norm = S(0);
  for (int trial = 0; trial < opt.max_linesearch_iter;) {
    Jn = forward(alpha);
    if (trial == 0) {
      S s2 = S(0);
      for (int i = 0; i < H * NU; ++i) s2 += (us[i] - un[i]) * (us[i] - un[i]);
      full_du_norm = km::sqrt(s2);
    }
    ++trial;
    if (!(Jn > J)) break;
    alpha *= S(opt.linesearch_decay);
  }
  for (int i = 0; i < (H + 1) * NX; ++i) xs[i] = xn[i];
  for (int i = 0; i < H * NU; ++i) us[i] = un[i];
  J = Jn;
  ++n_not_improved;
  if (Jn <= best + S(opt.best_cost_eps)) {
    for (int i = 0; i < (H + 1) * NX; ++i) x[i] = xn[i];
    for (int i = 0; i < H * NU; ++i) u[i] = un[i];
    best = Jn;
    n_not_improved = 0;
  }
  return full_du_norm < S(opt.eps) || n_not_improved > opt.not_improved_lim;
}

}  // namespace miso::contract
