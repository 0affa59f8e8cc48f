// The MISO losses (reference.md §3) on de-standardized candidates, with their gradients: control,
// state (rolled out through the task's step() from x*_0 and back-propagated with step_jacobians:
// a vector-Jacobian product per step), pairwise distance with the per-pair tanh soft clip, and the
// none / pd / wta / mix reductions. Gradient-checked in tests/host/nn/losses_test.cpp.
#pragma once

#include <string>

#include "miso/nn/model.hpp"

namespace miso::nn {

//! The reduced loss and its parts, each reduced like the total: mean over (b, k) for none / pd, the
//! selected head's value averaged over b for wta / mix. state is the unweighted L_state the
//! reference selects its best checkpoint by.
struct LossTerms {
  double total = 0, ctrl = 0, state = 0, pd = 0;
  //! Adds w times every term of r (sample-weighted means over batches).
  void add_scaled(const LossTerms& r, double w) {
    total += w * r.total; ctrl += w * r.ctrl; state += w * r.state; pd += w * r.pd;
  }
  void divide(double n) { total /= n; ctrl /= n; state /= n; pd /= n; }
};

//! u (B, T, K, NU) candidates in physical units (T = Task::H); u_star (B, T, NU) oracle controls;
//! x_star (B, T+1, NX) oracle states (row 0 = current state). du (B, T, K, NU) receives
//! d total / d u unless nullptr. The state loss runs only when w.state != 0.
template <class Task, class S>
LossTerms miso_loss_task(const typename Task::Params& params, LossKind kind, const LossWeights& w, const S* u, const S* u_star,
                         const S* x_star, int B, int K, S* du);

//! The same for a registered task by name (miso/task_registry.hpp), with its default parameters.
template <class S>
LossTerms miso_loss(const std::string& task, LossKind kind, const LossWeights& w, const S* u, const S* u_star, const S* x_star,
                    int B, int K, S* du);

}  // namespace miso::nn
