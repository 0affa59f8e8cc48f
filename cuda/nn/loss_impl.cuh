// Kernels and launcher of the MISO training loss for one task (cuda/nn/loss.h), included by
// loss_builtin.cu and, for a user's task, by cuda/register_task.cuh. The device twin of
// miso/nn/losses_task.hpp: the same float operations in the same order (the library compiles CUDA
// with -fmad=false, so nothing is contracted either), so that it matches the CPU to a few ulps
// (tests/cuda/loss_test.cpp); only the transcendental functions of the dynamics and tanh differ.
// One block per problem b, one thread per candidate k (strided when K > kMaxBlock):
//   de-standardize u -> per-candidate L_ctrl, L_state (+ its adjoint gradient), L_pd -> selection
//   (thread 0) -> each candidate's gradient, gathered by the candidate that owns it (no atomics);
// then one block sums the per-candidate values times their coefficients into the terms, in double
// and in a fixed order (deterministic). nvcc only.
#pragma once

#include <cuda_runtime.h>

#include <algorithm>
#include <cstddef>

#include "cuda/common/check.h"
#include "cuda/nn/loss.h"
#include "miso/error.hpp"

namespace miso::cuda::train {

namespace loss_kern {

constexpr int kMaxBlock = 128;     // threads per problem
constexpr int kReduceBlock = 256;  // threads of the final reduction

//! What the loss kernels read, by value.
struct Args {
  int B = 0, K = 0;
  int mix = 0, use_state = 0, use_pd = 0, select = 0;  // miso/nn/losses_task.hpp's flags
  double wc = 0, ws = 0, wp = 0, pd_scale = 0;
  const float* y = nullptr;
  const double* u_mean = nullptr;
  const double* u_scale = nullptr;
  const float* u_star = nullptr;
  const float* x_star = nullptr;
  float* dy = nullptr;
  float grad_scale = 1;
  double* pc = nullptr;  // (4, B*K): L_ctrl, L_state, L_pd, coefficient
  float* gs = nullptr;   // (B, K, T, NU): d L_state / d u
  float* u = nullptr;    // (B, T, K, NU): physical controls
};

//! u[t, k, d] of one problem's (T, K, NU) slice.
template <int NU>
__device__ __forceinline__ float uat(const float* ub, int K, int t, int k, int d) {
  return ub[(static_cast<size_t>(t) * K + k) * NU + d];
}

//! mean_t ||u_tk - u_tj||, computed as the CPU does: for the pair (min, max), 0 on the diagonal.
template <int T, int NU>
__device__ float pair_dist(const float* ub, int K, int k, int j) {
  if (k == j) return 0.f;
  const int a = k < j ? k : j, c = k < j ? j : k;
  float s = 0.f;
  for (int t = 0; t < T; ++t) {
    float n2 = 0.f;
    for (int d = 0; d < NU; ++d) {
      const float e = uat<NU>(ub, K, t, a, d) - uat<NU>(ub, K, t, c, d);
      n2 += e * e;
    }
    s += sqrtf(n2);
  }
  return s / static_cast<float>(T);
}

//! acc[t, :] += (or -=) gpair * n_t, n_t = (u_tk - u_tj) / ||u_tk - u_tj||, nothing where they coincide.
template <int T, int NU>
__device__ void add_pair(float* acc, const float* ub, int K, int k, int j, float gpair, bool minus) {
  for (int t = 0; t < T; ++t) {
    float n2 = 0.f;
    for (int d = 0; d < NU; ++d) {
      const float e = uat<NU>(ub, K, t, k, d) - uat<NU>(ub, K, t, j, d);
      n2 += e * e;
    }
    const float nrm = sqrtf(n2);
    if (nrm == 0.f) continue;
    for (int d = 0; d < NU; ++d) {
      const float n = (uat<NU>(ub, K, t, k, d) - uat<NU>(ub, K, t, j, d)) / nrm;
      acc[t * NU + d] = minus ? acc[t * NU + d] - gpair * n : acc[t * NU + d] + gpair * n;
    }
  }
}

//! d (c_k * pd * L_pd[k]) / d ||.|| of the pair (k, j), per time step.
template <int T>
__device__ float pair_coefficient(const Args& a, float c, int K, float dist) {
  const float th = tanhf(-static_cast<float>(a.pd_scale) * dist);
  return c * static_cast<float>(a.wp) / static_cast<float>(K) * (-static_cast<float>(a.pd_scale)) * (1.f - th * th) /
         static_cast<float>(T);
}

//! Candidate (b, k): L_ctrl, L_state and its gradient by the adjoint (when a gradient is wanted), L_pd.
template <class Task>
__device__ void candidate_losses(const typename Task::Params& p, const Args& a, const float* ub, int b, int k) {
  constexpr int NX = Task::NX, NU = Task::NU, T = Task::H;
  const int K = a.K;
  const size_t n = static_cast<size_t>(a.B) * K, i = static_cast<size_t>(b) * K + k;
  const float* us = a.u_star + static_cast<size_t>(b) * T * NU;
  float lc = 0.f;
  for (int t = 0; t < T; ++t)
    for (int d = 0; d < NU; ++d) {
      const float e = uat<NU>(ub, K, t, k, d) - us[t * NU + d];
      lc += e * e;
    }
  a.pc[i] = static_cast<double>(lc / static_cast<float>(T * NU));

  double Ls = 0.0;
  if (a.use_state) {
    // Only the states are kept per thread (the controls are read in place, d L / d x_t through
    // state_diff is recomputed on the way back: the same operations, so the same values).
    const float* xs = a.x_star + static_cast<size_t>(b) * (T + 1) * NX;
    const float* uk = ub + static_cast<size_t>(k) * NU;  // u_t of candidate k at uk + t * K * NU
    const size_t ut = static_cast<size_t>(K) * NU;
    float x[(T + 1) * NX], dd[NX];
    for (int j = 0; j < NX; ++j) x[j] = xs[j];
    for (int t = 0; t < T; ++t) Task::template step<float>(p, x + t * NX, uk + t * ut, x + (t + 1) * NX, nullptr);
    // d (mean over t = 1..T and the features of state_diff^2) / d x_t (slope 1, wraps included)
    auto direct = [&](int t, float* out) {
      Task::template state_diff<float>(p, x + t * NX, xs + t * NX, dd);
      for (int j = 0; j < NX; ++j) out[j] = 2.f * dd[j] / static_cast<float>(T * NX);
    };
    float ls = 0.f;
    for (int t = 1; t <= T; ++t) {
      Task::template state_diff<float>(p, x + t * NX, xs + t * NX, dd);
      for (int j = 0; j < NX; ++j) ls += dd[j] * dd[j];
    }
    Ls = static_cast<double>(ls / static_cast<float>(T * NX));
    if (a.dy) {  // adjoint: lam_T = direct_T; du_t = B_t^T lam_{t+1}; lam_t = direct_t + A_t^T lam_{t+1}
      float lam[NX], A[NX * NX], Bm[NX * NU], dt[NX];
      float* gs = a.gs + i * T * NU;
      direct(T, lam);
      for (int t = T - 1; t >= 0; --t) {
        Task::template step_jacobians<float>(p, x + t * NX, uk + t * ut, A, Bm);
        for (int d = 0; d < NU; ++d) {
          float g = 0.f;
          for (int r = 0; r < NX; ++r) g += Bm[r * NU + d] * lam[r];
          gs[t * NU + d] = g;
        }
        if (t > 0) direct(t, dt);
        else
          for (int j = 0; j < NX; ++j) dt[j] = 0.f;  // x_0 is given: the CPU's direct_0 = 0
        float nl[NX];
        for (int j = 0; j < NX; ++j) {
          float g = dt[j];
          for (int r = 0; r < NX; ++r) g += A[r * NX + j] * lam[r];
          nl[j] = g;
        }
        for (int j = 0; j < NX; ++j) lam[j] = nl[j];
      }
    }
  }
  a.pc[n + i] = Ls;

  double Lp = 0.0;
  if (a.use_pd) {  // mean_j tanh(-scale d[k][j]), self pair included
    float s = 0.f;
    for (int j = 0; j < K; ++j) s += tanhf(-static_cast<float>(a.pd_scale) * pair_dist<T, NU>(ub, K, k, j));
    Lp = static_cast<double>(s / static_cast<float>(K));
  }
  a.pc[2 * n + i] = Lp;
}

//! Problem b's coefficients of L_w[b, k] in the total (mean, or the selected head).
__device__ inline void coefficients(const Args& a, int b) {
  const int K = a.K;
  const size_t n = static_cast<size_t>(a.B) * K, o = static_cast<size_t>(b) * K;
  const double *Lc = a.pc + o, *Ls = a.pc + n + o, *Lp = a.pc + 2 * n + o;
  double* coef = a.pc + 3 * n + o;
  if (!a.select) {
    for (int k = 0; k < K; ++k) coef[k] = 1.0 / (static_cast<double>(a.B) * K);
    return;
  }
  int best = 0;
  double best_v = 0;
  for (int k = 0; k < K; ++k) {
    double v = a.wc * Lc[k] + a.ws * Ls[k];
    if (a.mix) v += a.wp * Lp[k];
    if (k == 0 || v < best_v) { best = k; best_v = v; }
  }
  for (int k = 0; k < K; ++k) coef[k] = k == best ? 1.0 / a.B : 0.0;
}

//! dy[b, :, kp, :]: the CPU's contributions to candidate kp's elements, in its order (outer k).
template <class Task>
__device__ void candidate_gradient(const Args& a, const float* ub, int b, int kp) {
  constexpr int NU = Task::NU, T = Task::H;
  const int K = a.K;
  const size_t n = static_cast<size_t>(a.B) * K;
  const double* coef = a.pc + 3 * n + static_cast<size_t>(b) * K;
  const float* us = a.u_star + static_cast<size_t>(b) * T * NU;
  const float wc = static_cast<float>(a.wc), ws = static_cast<float>(a.ws);
  float acc[T * NU];
  for (int e = 0; e < T * NU; ++e) acc[e] = 0.f;
  for (int k = 0; k < K; ++k) {
    const float c = static_cast<float>(coef[k]);
    if (c == 0.f) continue;
    if (k == kp) {
      const float* gs = a.gs + (static_cast<size_t>(b) * K + k) * T * NU;
      for (int t = 0; t < T; ++t)
        for (int d = 0; d < NU; ++d) {
          const float e = uat<NU>(ub, K, t, k, d) - us[t * NU + d];
          const float gc = 2.f * e / static_cast<float>(T * NU);
          acc[t * NU + d] += c * (wc * gc + ws * (a.use_state ? gs[t * NU + d] : 0.f));
        }
      if (!a.use_pd) continue;
      for (int j = 0; j < K; ++j)
        if (j != k) add_pair<T, NU>(acc, ub, K, k, j, pair_coefficient<T>(a, c, K, pair_dist<T, NU>(ub, K, k, j)), false);
    } else if (a.use_pd) {  // kp is the other end of the pair (k, kp)
      add_pair<T, NU>(acc, ub, K, k, kp, pair_coefficient<T>(a, c, K, pair_dist<T, NU>(ub, K, k, kp)), true);
    }
  }
  float* dyb = a.dy + static_cast<size_t>(b) * T * K * NU;
  for (int t = 0; t < T; ++t)
    for (int d = 0; d < NU; ++d) {
      float g = acc[t * NU + d];
      if (a.u_scale) g = g * static_cast<float>(a.u_scale[d]);  // the trainer's order: scale, then share
      dyb[(static_cast<size_t>(t) * K + kp) * NU + d] = g * a.grad_scale;
    }
}

template <class Task>
__global__ void __launch_bounds__(kMaxBlock) loss_kernel(typename Task::Params p, Args a) {
  constexpr int NU = Task::NU, T = Task::H;
  const int b = blockIdx.x;
  const size_t slice = static_cast<size_t>(T) * a.K * NU;
  float* ub = a.u + b * slice;
  const float* yb = a.y + b * slice;
  for (size_t e = threadIdx.x; e < slice; e += blockDim.x) {  // the trainer's to_physical: double, then float
    const int d = static_cast<int>(e % NU);
    ub[e] = a.u_scale ? static_cast<float>(static_cast<double>(yb[e]) * a.u_scale[d] + a.u_mean[d]) : yb[e];
  }
  __syncthreads();
  for (int k = threadIdx.x; k < a.K; k += blockDim.x) candidate_losses<Task>(p, a, ub, b, k);
  __syncthreads();
  if (threadIdx.x == 0) coefficients(a, b);
  __syncthreads();
  if (!a.dy) return;
  for (int k = threadIdx.x; k < a.K; k += blockDim.x) candidate_gradient<Task>(a, ub, b, k);
}

//! terms = sum over (b, k) of coefficient x (L_w, L_ctrl, L_state, L_pd): per-thread strided sums,
//! then a fixed tree (the same order every call; not the CPU's sequential order, a few double ulps off).
template <class Task>  // templated only so that every including translation unit may define it
__global__ void __launch_bounds__(kReduceBlock) loss_reduce_kernel(Args a, double* terms) {
  __shared__ double sm[4][kReduceBlock];
  const int tid = threadIdx.x;
  const size_t n = static_cast<size_t>(a.B) * a.K;
  const double *Lc = a.pc, *Ls = a.pc + n, *Lp = a.pc + 2 * n, *coef = a.pc + 3 * n;
  double s[4] = {0, 0, 0, 0};
  for (size_t i = tid; i < n; i += kReduceBlock) {
    const double c = coef[i];
    s[0] += c * (a.wc * Lc[i] + a.ws * Ls[i] + (a.use_pd ? a.wp * Lp[i] : 0.0));
    s[1] += c * Lc[i];
    s[2] += c * Ls[i];
    s[3] += c * Lp[i];
  }
  for (int q = 0; q < 4; ++q) sm[q][tid] = s[q];
  __syncthreads();
  for (int h = kReduceBlock / 2; h > 0; h >>= 1) {
    if (tid < h)
      for (int q = 0; q < 4; ++q) sm[q][tid] += sm[q][tid + h];
    __syncthreads();
  }
  if (tid == 0)
    for (int q = 0; q < 4; ++q) terms[q] = sm[q][0];
}

}  // namespace loss_kern

//! LaunchLossFn for Task (see miso_loss in cuda/nn/loss.h), with Task's default parameters.
template <class Task>
void launch_loss_task(nn::LossKind kind, const nn::LossWeights& w, const float* y, const double* u_mean, const double* u_scale,
                      const float* u_star, const float* x_star, int B, int K, float* dy, float grad_scale, double* terms,
                      LossWorkspace& ws, cudaStream_t s) {
  using namespace loss_kern;
  constexpr int NU = Task::NU, T = Task::H;
  MISO_CHECK(B >= 1 && K >= 1, "CUDA loss (", Task::kName, "): need B >= 1 and K >= 1, got B = ", B, ", K = ", K);
  MISO_CHECK(y != nullptr && u_star != nullptr && terms != nullptr, "CUDA loss (", Task::kName,
             "): y, u_star and terms must be device pointers, got nullptr");
  MISO_CHECK((u_mean == nullptr) == (u_scale == nullptr), "CUDA loss (", Task::kName,
             "): u_mean and u_scale are both given or both nullptr (identity)");
  Args a;
  a.B = B;
  a.K = K;
  a.mix = kind == nn::LossKind::Mix;
  a.use_state = w.state != 0;
  a.use_pd = (kind == nn::LossKind::Pd || kind == nn::LossKind::Mix) && w.pd != 0 && K > 1;
  a.select = kind == nn::LossKind::Wta || kind == nn::LossKind::Mix;
  a.wc = w.ctrl;
  a.ws = w.state;
  a.wp = w.pd;
  a.pd_scale = w.pd_scale;
  MISO_CHECK(!a.use_state || x_star != nullptr, "CUDA loss (", Task::kName, "): the state loss (w.state != 0) needs x_star");
  a.y = y;
  a.u_mean = u_mean;
  a.u_scale = u_scale;
  a.u_star = u_star;
  a.x_star = x_star;
  a.dy = dy;
  a.grad_scale = grad_scale;
  const size_t n = static_cast<size_t>(B) * K, controls = n * T * NU;
  ws.per_candidate.reserve(4 * n);
  ws.grad_parts.reserve(2 * controls);
  a.pc = ws.per_candidate.data();
  a.gs = ws.grad_parts.data();
  a.u = ws.grad_parts.data() + controls;
  const int threads = std::min(kMaxBlock, (K + 31) / 32 * 32);
  loss_kernel<Task><<<static_cast<unsigned>(B), threads, 0, s>>>(typename Task::Params{}, a);
  MISO_CUDA_CHECK_LAUNCH("loss_kernel");
  loss_reduce_kernel<Task><<<1, kReduceBlock, 0, s>>>(a, terms);
  MISO_CUDA_CHECK_LAUNCH("loss_reduce_kernel");
}

//! Makes miso_loss(Task::kName, ...) find Task's kernels (called by miso::cuda::register_task<Task>()).
template <class Task>
void register_task_loss() {
  register_loss_kernels(Task::kName, &launch_loss_task<Task>);
}

}  // namespace miso::cuda::train
