// MISO losses: gradients against central differences in double for every reduction, with the state
// loss through each task's dynamics; values against direct formulas on tiny cases.
#include "miso/nn/losses.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "host/nn/gradcheck.hpp"
#include "miso/tasks.hpp"

namespace miso::nn {
namespace {

struct Case {
  std::string task;
  LossKind kind;
};

// Oracle states = rollout of the oracle controls; candidates = oracle + noise, so differences stay
// small (no angle wrap crossing) and controls stay inside their bounds (no clamp kink).
template <class Task>
void make_problem(int B, int K, std::mt19937_64& rng, std::vector<double>& u, std::vector<double>& us, std::vector<double>& xs) {
  constexpr int NX = Task::NX, NU = Task::NU, T = Task::H;
  typename Task::Params p;
  double lb[NU], ub[NU];
  Task::control_bounds(p, lb, ub);
  us.resize(static_cast<size_t>(B) * T * NU);
  xs.resize(static_cast<size_t>(B) * (T + 1) * NX);
  u.resize(static_cast<size_t>(B) * T * K * NU);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int b = 0; b < B; ++b) {
    double* x = xs.data() + static_cast<size_t>(b) * (T + 1) * NX;
    for (int i = 0; i < NX; ++i) x[i] = 0.3 * U(rng);
    if constexpr (NX == 5) x[3] = 5 + U(rng);  // driving: moving forward
    for (int t = 0; t < T; ++t) {
      for (int d = 0; d < NU; ++d) us[(static_cast<size_t>(b) * T + t) * NU + d] = 0.3 * ub[d] * U(rng);
      Task::step(p, x + t * NX, us.data() + (static_cast<size_t>(b) * T + t) * NU, x + (t + 1) * NX, static_cast<double*>(nullptr));
    }
    for (int t = 0; t < T; ++t)
      for (int k = 0; k < K; ++k)
        for (int d = 0; d < NU; ++d)
          u[((static_cast<size_t>(b) * T + t) * K + k) * NU + d] = us[(static_cast<size_t>(b) * T + t) * NU + d] + 0.2 * ub[d] * U(rng);
  }
}

class LossGrad : public ::testing::TestWithParam<Case> {};

TEST_P(LossGrad, MatchesCentralDifferences) {
  const Case c = GetParam();
  const int B = 3, K = 4;
  std::mt19937_64 rng(17);
  std::vector<double> u, us, xs;
  with_builtin_task(c.task, [&](auto t) { make_problem<decltype(t)>(B, K, rng, u, us, xs); });
  LossWeights w = default_loss_weights(c.task, c.kind);
  if (w.state == 0) w.state = 0.5;  // exercise the state loss everywhere
  if ((c.kind == LossKind::Pd || c.kind == LossKind::Mix) && w.pd == 0) w.pd = 0.1;
  std::vector<double> du(u.size());
  const LossTerms r = miso_loss<double>(c.task, c.kind, w, u.data(), us.data(), xs.data(), B, K, du.data());
  EXPECT_GT(r.state, 0.0);
  EXPECT_GT(r.ctrl, 0.0);
  if (c.kind == LossKind::Pd || c.kind == LossKind::Mix) EXPECT_LT(r.pd, 0.0);
  if (c.kind == LossKind::Wta) {
    // Away from ties: per problem, the winner's L_w beats the runner-up by far more than the
    // finite-difference step can change it (L_w[b, k] = the loss of candidate k alone).
    with_builtin_task(c.task, [&](auto t) {
      using Task = decltype(t);
      constexpr int T = Task::H, NU = Task::NU, NX = Task::NX;
      for (int b = 0; b < B; ++b) {
        std::vector<double> lw;
        for (int k = 0; k < K; ++k) {
          std::vector<double> uk(T * NU);
          for (int i = 0; i < T; ++i)
            for (int d = 0; d < NU; ++d) uk[i * NU + d] = u[((static_cast<size_t>(b) * T + i) * K + k) * NU + d];
          lw.push_back(miso_loss<double>(c.task, LossKind::None, w, uk.data(), us.data() + b * T * NU, xs.data() + b * (T + 1) * NX, 1,
                                         1, nullptr).total);
        }
        std::sort(lw.begin(), lw.end());
        EXPECT_GT(lw[1] - lw[0], 1e-4 * lw[1]) << "problem " << b << " is near a tie";
      }
    });
  }
  auto f = [&]() { return miso_loss<double>(c.task, c.kind, w, u.data(), us.data(), xs.data(), B, K, nullptr).total; };
  const auto num = test::numeric_gradient(f, u);
  const double e = test::max_rel_error(du, num);
  std::printf("[loss grad %s %s] max rel error %.3g\n", c.task.c_str(), loss_kind_name(c.kind), e);
  EXPECT_LE(e, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(
    Kinds, LossGrad,
    ::testing::Values(Case{"cartpole", LossKind::None}, Case{"cartpole", LossKind::Pd}, Case{"cartpole", LossKind::Wta},
                      Case{"cartpole", LossKind::Mix}, Case{"driving", LossKind::None}, Case{"driving", LossKind::Pd},
                      Case{"driving", LossKind::Wta}, Case{"driving", LossKind::Mix}, Case{"reacher", LossKind::Mix},
                      Case{"toy", LossKind::Wta}, Case{"toy", LossKind::Mix}),
    [](const auto& info) { return info.param.task + "_" + loss_kind_name(info.param.kind); });

// Toy (NX = NU = 1, H = 5), K = 2, one problem, by hand.
TEST(Losses, ToyValuesByHand) {
  const std::vector<double> us = {1, 1, 0, 0, 0}, xs = {0, 1, 2, 2, 2, 2};
  // candidate 0 = oracle; candidate 1 = all zeros. Layout (B=1, T=5, K=2, NU=1).
  std::vector<double> u(10, 0.0);
  for (int t = 0; t < 5; ++t) u[t * 2 + 0] = us[t];
  LossWeights w{0.1, 1.0, 1.0, 1.0};
  // L_ctrl = (0, 2/5); states of candidate 1 stay 0: L_state = (0, (1 + 4*4)/5 = 17/5).
  // d(0,1) = mean_t |u_t0 - u_t1| = 2/5; L_pd = (tanh(0) + tanh(-0.4)) / 2 for both.
  const double lpd = std::tanh(-0.4) / 2;
  LossTerms none = miso_loss<double>("toy", LossKind::None, w, u.data(), us.data(), xs.data(), 1, 2, nullptr);
  EXPECT_NEAR(none.total, (0.1 * 0.4 + 17.0 / 5) / 2, 1e-15);
  EXPECT_NEAR(none.state, 17.0 / 10, 1e-15);
  LossTerms pd = miso_loss<double>("toy", LossKind::Pd, w, u.data(), us.data(), xs.data(), 1, 2, nullptr);
  EXPECT_NEAR(pd.total, (0.1 * 0.4 + 17.0 / 5) / 2 + lpd, 1e-15);
  EXPECT_NEAR(pd.pd, lpd, 1e-15);
  LossTerms wta = miso_loss<double>("toy", LossKind::Wta, w, u.data(), us.data(), xs.data(), 1, 2, nullptr);
  EXPECT_NEAR(wta.total, 0.0, 1e-15);  // the oracle candidate wins
  LossTerms mix = miso_loss<double>("toy", LossKind::Mix, w, u.data(), us.data(), xs.data(), 1, 2, nullptr);
  EXPECT_NEAR(mix.total, lpd, 1e-15);
  // WTA sends gradient only to the winner: perturb candidate 1 and the gradient there is zero.
  std::vector<double> du(10);
  u[1] = 0.3;
  miso_loss<double>("toy", LossKind::Wta, w, u.data(), us.data(), xs.data(), 1, 2, du.data());
  for (int t = 0; t < 5; ++t) EXPECT_EQ(du[t * 2 + 1], 0.0);
}

}  // namespace
}  // namespace miso::nn
