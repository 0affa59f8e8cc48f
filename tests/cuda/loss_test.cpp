// The GPU MISO loss (cuda/nn/loss.h) against the CPU loss (miso/nn/losses_task.hpp) on every
// built-in task, loss kind, with and without the state loss, for several (B, K): the terms, dy
// (standardized outputs in, the trainer's de-standardization and gradient scaling applied to the CPU
// side), the per-candidate values and the WTA selection; plus the registration and argument errors.
#include "cuda/nn/loss.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "cuda/common/buffer.h"
#include "cuda/device_info.h"
#include "miso/nn/losses_task.hpp"
#include "host/nn/scaler.hpp"
#include "miso/error.hpp"
#include "miso/tasks.hpp"

namespace miso::cuda::train {
namespace {

struct Problem {
  int B = 0, K = 0;
  std::vector<float> y, us, xs;  // y (B, T, K, NU) standardized; us (B, T, NU), xs (B, T+1, NX) physical
  nn::Scaler scaler;             // of the controls; empty = identity
};

// Oracle: x* rolled through Task::step in float from a sampled state under random controls u*;
// candidates u* + noise (small: no angle wrap crossing, controls inside their bounds), standardized
// by a random scaler when `scaled`.
template <class Task>
Problem make_problem(int B, int K, bool scaled, std::mt19937_64& rng) {
  constexpr int NX = Task::NX, NU = Task::NU, T = Task::H;
  const typename Task::Params p{};
  float lb[NU], ub[NU];
  Task::control_bounds(p, lb, ub);
  std::uniform_real_distribution<double> U(-1, 1);
  Problem P;
  P.B = B;
  P.K = K;
  if (scaled)
    for (int d = 0; d < NU; ++d) {
      P.scaler.mean.push_back(0.2 * ub[d] * U(rng));
      P.scaler.scale.push_back(ub[d] * (0.3 + 0.1 * (U(rng) + 1)));
    }
  P.us.resize(static_cast<size_t>(B) * T * NU);
  P.xs.resize(static_cast<size_t>(B) * (T + 1) * NX);
  P.y.resize(static_cast<size_t>(B) * T * K * NU);
  for (int b = 0; b < B; ++b) {
    float* x = P.xs.data() + static_cast<size_t>(b) * (T + 1) * NX;
    float* us = P.us.data() + static_cast<size_t>(b) * T * NU;
    for (int i = 0; i < NX; ++i) x[i] = static_cast<float>(0.3 * U(rng));
    if constexpr (std::is_same_v<Task, DrivingTask>) x[3] = static_cast<float>(5 + U(rng));  // moving forward
    for (int t = 0; t < T; ++t) {
      for (int d = 0; d < NU; ++d) us[t * NU + d] = static_cast<float>(0.3 * ub[d] * U(rng));
      Task::template step<float>(p, x + t * NX, us + t * NU, x + (t + 1) * NX, nullptr);
    }
    for (int t = 0; t < T; ++t)
      for (int k = 0; k < K; ++k)
        for (int d = 0; d < NU; ++d) {
          const double u = us[t * NU + d] + 0.2 * ub[d] * U(rng);
          P.y[((static_cast<size_t>(b) * T + t) * K + k) * NU + d] =
              static_cast<float>(scaled ? nn::standardize(P.scaler, u, d) : u);
        }
  }
  return P;
}

struct Out {
  double terms[4] = {};     // total, ctrl, state, pd
  std::vector<float> dy;    // (B, T, K, NU)
  std::vector<double> pc;   // GPU only: the workspace's (4, B*K) per-candidate values
};

// What the CPU trainer does (host/nn/trainer.cpp): to_physical, miso_loss, du * float(scale) * share.
template <class Task>
Out cpu_loss(const Problem& P, nn::LossKind kind, const nn::LossWeights& w, float grad_scale) {
  constexpr int NU = Task::NU;
  std::vector<float> u(P.y.size()), du(P.y.size());
  for (size_t i = 0; i < P.y.size(); ++i) u[i] = static_cast<float>(nn::destandardize(P.scaler, P.y[i], static_cast<int>(i % NU)));
  const nn::LossTerms r =
      nn::miso_loss_task<Task, float>(typename Task::Params{}, kind, w, u.data(), P.us.data(), P.xs.data(), P.B, P.K, du.data());
  Out o;
  o.terms[0] = r.total; o.terms[1] = r.ctrl; o.terms[2] = r.state; o.terms[3] = r.pd;
  o.dy = du;
  for (size_t i = 0; i < du.size(); ++i) {
    if (!P.scaler.scale.empty()) o.dy[i] *= static_cast<float>(P.scaler.scale[i % NU]);
    o.dy[i] *= grad_scale;
  }
  return o;
}

Out gpu_loss(const std::string& task, const Problem& P, nn::LossKind kind, const nn::LossWeights& w, float grad_scale,
             bool want_dy, LossWorkspace& ws) {
  DeviceBuffer<float> y(P.y.size()), us(P.us.size()), xs(P.xs.size()), dy(P.y.size());
  DeviceBuffer<double> mean(P.scaler.mean.size()), scale(P.scaler.scale.size()), terms(4);
  y.upload(P.y.data(), P.y.size());
  us.upload(P.us.data(), P.us.size());
  xs.upload(P.xs.data(), P.xs.size());
  mean.upload(P.scaler.mean.data(), P.scaler.mean.size());
  scale.upload(P.scaler.scale.data(), P.scaler.scale.size());
  dy.fill_bytes(0xFF);  // NaN: every element must be written
  terms.fill_bytes(0xFF);
  const bool scaled = !P.scaler.mean.empty();
  miso_loss(task, kind, w, y.data(), scaled ? mean.data() : nullptr, scaled ? scale.data() : nullptr, us.data(), xs.data(), P.B,
            P.K, want_dy ? dy.data() : nullptr, grad_scale, terms.data(), ws, nullptr);
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
  Out o;
  terms.download(o.terms, 4);
  o.dy = dy.to_host();
  o.pc.resize(4 * static_cast<size_t>(P.B) * P.K);
  ws.per_candidate.download(o.pc.data(), o.pc.size());
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
  return o;
}

// Terms: relative 1e-5. Both sides sum the same float per-candidate values; they differ only by the
// GPU's transcendental functions (sin/cos/tan/tanh within 1-2 ulps of glibc's) carried through at
// most 40 steps of dynamics, and by the order of the final double sum. A zero term (no state loss,
// no pairwise term) must be exactly zero on both.
void expect_terms(const double* g, const double* c, const std::string& what) {
  const char* names[4] = {"total", "ctrl", "state", "pd"};
  for (int q = 0; q < 4; ++q) EXPECT_LE(std::abs(g[q] - c[q]), 1e-5 * std::abs(c[q])) << what << " " << names[q] << ": gpu " << g[q] << " cpu " << c[q];
}

// dy: |gpu - cpu| <= 1e-6 max|cpu| + 1e-4 |cpu|. Each element is a float sum in the CPU's order, so
// it agrees to ulps up to the same transcendental differences; through the rollout and adjoint those
// grow with the horizon (1e-4 relative leaves room for ~1000 ulps), and an element that is a sum with
// cancellation (control vs state vs pairwise parts, the +- pair terms) is only meaningful relative to
// the array's scale, hence the absolute part. A wrong sign, index or selection is off by O(|cpu|).
void expect_dy(const std::vector<float>& g, const std::vector<float>& c, const std::string& what) {
  ASSERT_EQ(g.size(), c.size());
  float mx = 0;
  for (float v : c) mx = std::max(mx, std::abs(v));
  int bad = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    const double tol = 1e-6 * mx + 1e-4 * std::abs(c[i]);
    if (!(std::abs(static_cast<double>(g[i]) - c[i]) <= tol)) {  // NaN fails
      if (++bad <= 5) ADD_FAILURE() << what << " dy[" << i << "]: gpu " << g[i] << " cpu " << c[i] << " (max |cpu| " << mx << ")";
    }
  }
  EXPECT_EQ(bad, 0) << what << ": " << bad << " of " << c.size() << " dy elements off";
}

// The per-candidate L_ctrl / L_state (workspace rows 0 and 1) against the CPU loss of each candidate
// alone, and for WTA the GPU's selection (coefficient row) against the argmin of the CPU's L_w.
template <class Task>
void expect_per_candidate(const Problem& P, nn::LossKind kind, const nn::LossWeights& w, const Out& g, const std::string& what) {
  constexpr int NX = Task::NX, NU = Task::NU, T = Task::H;
  const size_t n = static_cast<size_t>(P.B) * P.K;
  for (int b = 0; b < P.B; ++b) {
    std::vector<double> lw(P.K);
    for (int k = 0; k < P.K; ++k) {
      std::vector<float> uk(T * NU);
      for (int t = 0; t < T; ++t)
        for (int d = 0; d < NU; ++d)
          uk[t * NU + d] = static_cast<float>(
              nn::destandardize(P.scaler, P.y[((static_cast<size_t>(b) * T + t) * P.K + k) * NU + d], d));
      const nn::LossTerms r = nn::miso_loss_task<Task, float>(typename Task::Params{}, nn::LossKind::None, w, uk.data(),
                                                              P.us.data() + static_cast<size_t>(b) * T * NU,
                                                              P.xs.data() + static_cast<size_t>(b) * (T + 1) * NX, 1, 1, nullptr);
      const size_t i = static_cast<size_t>(b) * P.K + k;
      EXPECT_LE(std::abs(g.pc[i] - r.ctrl), 1e-5 * r.ctrl) << what << " L_ctrl of (" << b << ", " << k << ")";
      EXPECT_LE(std::abs(g.pc[n + i] - r.state), 1e-5 * r.state) << what << " L_state of (" << b << ", " << k << ")";
      lw[k] = w.ctrl * r.ctrl + w.state * r.state;
    }
    if (kind != nn::LossKind::Wta) continue;
    int best = 0, second = -1;
    for (int k = 1; k < P.K; ++k) {
      if (lw[k] < lw[best]) { second = best; best = k; }
      else if (second < 0 || lw[k] < lw[second]) second = k;
    }
    if (second >= 0 && lw[second] - lw[best] <= 1e-5 * lw[second]) continue;  // near tie: either is right
    for (int k = 0; k < P.K; ++k)
      EXPECT_EQ(g.pc[3 * n + static_cast<size_t>(b) * P.K + k] != 0.0, k == best) << what << " selection of problem " << b;
  }
}

nn::LossWeights weights(const std::string& task, nn::LossKind kind, bool state) {
  nn::LossWeights w = nn::default_loss_weights(task, kind);
  if (!state) w.state = 0;
  else if (w.state == 0) w.state = 1;
  if ((kind == nn::LossKind::Pd || kind == nn::LossKind::Mix) && w.pd == 0) w.pd = 0.1;
  return w;
}

struct Case {
  std::string task;
  nn::LossKind kind;
};
std::string case_name(const ::testing::TestParamInfo<Case>& i) { return i.param.task + "_" + nn::loss_kind_name(i.param.kind); }

class GpuLoss : public ::testing::TestWithParam<Case> {};

TEST_P(GpuLoss, MatchesCpu) {
  if (visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  register_builtin_loss_kernels();
  const Case c = GetParam();
  std::mt19937_64 rng(1234);
  LossWorkspace ws;  // shared by every call: grown and reused across sizes
  with_builtin_task(c.task, [&](auto t) {
    using Task = decltype(t);
    for (bool state : {false, true})
      for (int B : {1, 7, 64})
        for (int K : {1, 8}) {
          const nn::LossWeights w = weights(c.task, c.kind, state);
          const bool scaled = B != 7;
          const float grad_scale = B == 64 ? 0.37f : 1.f;
          const Problem P = make_problem<Task>(B, K, scaled, rng);
          const std::string what = c.task + " " + nn::loss_kind_name(c.kind) + " state " + std::to_string(w.state) + " B " +
                                   std::to_string(B) + " K " + std::to_string(K) + (scaled ? " scaled" : "");
          const Out cpu = cpu_loss<Task>(P, c.kind, w, grad_scale);
          const Out gpu = gpu_loss(c.task, P, c.kind, w, grad_scale, true, ws);
          expect_terms(gpu.terms, cpu.terms, what);
          expect_dy(gpu.dy, cpu.dy, what);
          expect_per_candidate<Task>(P, c.kind, w, gpu, what);
        }
  });
}

INSTANTIATE_TEST_SUITE_P(
    AllTasks, GpuLoss,
    ::testing::ValuesIn([] {
      std::vector<Case> v;
      for (const std::string& t : builtin_task_names())
        for (nn::LossKind k : {nn::LossKind::None, nn::LossKind::Pd, nn::LossKind::Wta, nn::LossKind::Mix}) v.push_back({t, k});
      return v;
    }()),
    case_name);

// K = 32 (more than one warp's worth of pairs per candidate) and K = 200 (candidates beyond one block:
// each thread handles several), with the state and pairwise terms on.
TEST(GpuLossLargeK, MatchesCpu) {
  if (visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  register_builtin_loss_kernels();
  std::mt19937_64 rng(99);
  LossWorkspace ws;
  for (nn::LossKind kind : {nn::LossKind::Pd, nn::LossKind::Mix})
    for (int K : {32, 200}) {
      const nn::LossWeights w = weights("driving", kind, true);
      const Problem P = make_problem<DrivingTask>(7, K, true, rng);
      const std::string what = std::string("driving ") + nn::loss_kind_name(kind) + " K " + std::to_string(K);
      const Out cpu = cpu_loss<DrivingTask>(P, kind, w, 1.f);
      const Out gpu = gpu_loss("driving", P, kind, w, 1.f, true, ws);
      expect_terms(gpu.terms, cpu.terms, what);
      expect_dy(gpu.dy, cpu.dy, what);
    }
}

// dy = nullptr (validation): the same terms, and dy untouched.
TEST(GpuLossTermsOnly, MatchesCpu) {
  if (visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  register_builtin_loss_kernels();
  std::mt19937_64 rng(5);
  LossWorkspace ws;
  for (const std::string& task : builtin_task_names())
    with_builtin_task(task, [&](auto t) {
      using Task = decltype(t);
      const nn::LossWeights w = weights(task, nn::LossKind::Mix, true);
      const Problem P = make_problem<Task>(9, 8, true, rng);
      const Out cpu = cpu_loss<Task>(P, nn::LossKind::Mix, w, 1.f);
      const Out gpu = gpu_loss(task, P, nn::LossKind::Mix, w, 1.f, false, ws);
      expect_terms(gpu.terms, cpu.terms, task + " terms only");
      for (float v : gpu.dy) ASSERT_TRUE(std::isnan(v)) << task << ": dy written although nullptr was passed";
    });
}

TEST(GpuLossRegistry, BuiltinsRegisteredUnknownThrows) {
  if (visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  register_builtin_loss_kernels();
  for (const std::string& task : builtin_task_names()) EXPECT_TRUE(has_loss_kernels(task)) << task;
  EXPECT_FALSE(has_loss_kernels("no_such_task"));
  LossWorkspace ws;
  try {
    miso_loss("no_such_task", nn::LossKind::None, nn::LossWeights{}, nullptr, nullptr, nullptr, nullptr, nullptr, 1, 1, nullptr, 1.f,
              nullptr, ws, nullptr);
    ADD_FAILURE() << "an unknown task did not throw";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no_such_task"), std::string::npos) << m;
    EXPECT_NE(m.find("register_task"), std::string::npos) << m;
  }
}

TEST(GpuLossArgs, RejectsBadSizesAndPointers) {
  if (visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  register_builtin_loss_kernels();
  DeviceBuffer<float> y(5 * 2), us(5), xs(6), dy(5 * 2);
  DeviceBuffer<double> terms(4), scale(1);
  LossWorkspace ws;
  const nn::LossWeights w;
  auto call = [&](int B, int K, const float* yp, const double* mean, const double* sc, const float* xsp, double* tp) {
    miso_loss("toy", nn::LossKind::None, w, yp, mean, sc, us.data(), xsp, B, K, dy.data(), 1.f, tp, ws, nullptr);
  };
  EXPECT_THROW(call(0, 1, y.data(), nullptr, nullptr, xs.data(), terms.data()), Error);
  EXPECT_THROW(call(1, 0, y.data(), nullptr, nullptr, xs.data(), terms.data()), Error);
  EXPECT_THROW(call(1, 1, nullptr, nullptr, nullptr, xs.data(), terms.data()), Error);
  EXPECT_THROW(call(1, 1, y.data(), nullptr, nullptr, xs.data(), nullptr), Error);
  EXPECT_THROW(call(1, 1, y.data(), nullptr, scale.data(), xs.data(), terms.data()), Error);  // mean without scale
  nn::LossWeights ws1 = w;
  ws1.state = 1;
  EXPECT_THROW(miso_loss("toy", nn::LossKind::None, ws1, y.data(), nullptr, nullptr, us.data(), nullptr, 1, 1, dy.data(), 1.f,
                         terms.data(), ws, nullptr),
               Error);  // the state loss needs x_star
  EXPECT_NO_THROW(call(1, 2, y.data(), nullptr, nullptr, xs.data(), terms.data()));
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
}

}  // namespace
}  // namespace miso::cuda::train
