// Reference implementations of the Transformer's layers; see layers.hpp.
// Threading is ours, not Eigen's: Eigen's own GEMM threading (which starts a team for products as
// small as 40 x 64 x 192 and costs milliseconds on a loaded 2-core machine) is off in this file, and
// large products are split by rows of the output across the OpenMP team, each part a serial Eigen
// product. The split depends only on the sizes and the team size, so results are reproducible.
#define EIGEN_DONT_PARALLELIZE
#include "host/nn/layers.hpp"

#include <omp.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "kernels/common/dropout.hpp"

namespace miso::nn {

namespace {
template <class S> using MatR = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class S> using Map = Eigen::Map<MatR<S>>;
template <class S> using CMap = Eigen::Map<const MatR<S>>;
template <class S> using VecMap = Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, 1>>;
template <class S> using CVecMap = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>>;
using Stride = Eigen::OuterStride<>;
template <class S> using SMap = Eigen::Map<MatR<S>, 0, Stride>;
template <class S> using CSMap = Eigen::Map<const MatR<S>, 0, Stride>;

// Team size for a product with `rows` output rows and `work` multiply-adds: serial when small.
int team_size(int64_t rows, double work) {
  if (work < 2e6 || rows < 16) return 1;
  return std::max(1, std::min<int>(omp_get_max_threads(), static_cast<int>(rows / 8)));
}
// [begin, end) of part i of n over `rows` rows, in multiples of 8 rows.
void split(int64_t rows, int i, int n, int64_t* begin, int64_t* end) {
  const int64_t blocks = (rows + 7) / 8;
  *begin = std::min(rows, blocks * i / n * 8);
  *end = std::min(rows, blocks * (i + 1) / n * 8);
}

template <class Dst, class Src>
void apply_grad(Dst&& dst, const Src& src, GradientMode mode) {
  if (mode == GradientMode::Overwrite) dst = src;
  else if (mode == GradientMode::Accumulate) dst += src;
}
}  // namespace

template <class S>
void linear_forward(S* out, const S* inp, const S* w, const S* b, int N, int IC, int OC) {
  const int nt = team_size(N, double(N) * IC * OC);
#pragma omp parallel num_threads(nt) if (nt > 1)
  {
    int64_t r0, r1;
    split(N, omp_get_thread_num(), omp_get_num_threads(), &r0, &r1);
    if (r1 > r0) {
      Map<S> Y(out + r0 * OC, r1 - r0, OC);
      Y.noalias() = CMap<S>(inp + r0 * IC, r1 - r0, IC) * CMap<S>(w, OC, IC).transpose();
      if (b) Y.rowwise() += CVecMap<S>(b, OC).transpose();
    }
  }
}

template <class S>
void linear_backward(S* dinp, S* dw, S* db, const S* dout, const S* inp, const S* w, int N, int IC, int OC, GradientMode mode) {
  const int nt = team_size(N, double(N) * IC * OC);
#pragma omp parallel num_threads(nt) if (nt > 1)
  {
    const int i = omp_get_thread_num(), n = omp_get_num_threads();
    int64_t r0, r1;
    // dinp: rows of the batch
    split(N, i, n, &r0, &r1);
    if (dinp && r1 > r0) Map<S>(dinp + r0 * IC, r1 - r0, IC).noalias() += CMap<S>(dout + r0 * OC, r1 - r0, OC) * CMap<S>(w, OC, IC);
    // dw, db: rows of the weight (output channels), each a full sum over the batch in one thread
    split(OC, i, n, &r0, &r1);
    if (mode != GradientMode::Ignore && r1 > r0) {
      using CSMapS = Eigen::Map<const MatR<S>, 0, Stride>;
      CSMapS dY(dout + r0, N, r1 - r0, Stride(OC));
      if (dw) {
        Map<S> dW(dw + r0 * IC, r1 - r0, IC);
        if (mode == GradientMode::Overwrite) dW.noalias() = dY.transpose() * CMap<S>(inp, N, IC);
        else dW.noalias() += dY.transpose() * CMap<S>(inp, N, IC);
      }
      if (db) apply_grad(VecMap<S>(db + r0, r1 - r0), dY.colwise().sum().transpose(), mode);
    }
  }
}

template <class S>
void layernorm_forward(S* out, S* mean, S* rstd, const S* inp, const S* w, int N, int C) {
  const S eps = S(1e-5);
#pragma omp parallel for schedule(static) if (N > 2048)
  for (int i = 0; i < N; ++i) {
    const S* x = inp + static_cast<int64_t>(i) * C;
    S m = 0;
    for (int c = 0; c < C; ++c) m += x[c];
    m /= S(C);
    S v = 0;
    for (int c = 0; c < C; ++c) { const S d = x[c] - m; v += d * d; }
    v /= S(C);
    const S r = S(1) / std::sqrt(v + eps);
    S* y = out + static_cast<int64_t>(i) * C;
    for (int c = 0; c < C; ++c) y[c] = (x[c] - m) * r * w[c];
    mean[i] = m;
    rstd[i] = r;
  }
}

template <class S>
void layernorm_backward(S* dinp, S* dw, const S* dout, const S* inp, const S* w, const S* mean, const S* rstd, int N, int C,
                        GradientMode mode) {
#pragma omp parallel for schedule(static) if (N > 2048)
  for (int i = 0; i < N; ++i) {
    const S* x = inp + static_cast<int64_t>(i) * C;
    const S* dy = dout + static_cast<int64_t>(i) * C;
    S* dx = dinp + static_cast<int64_t>(i) * C;
    const S m = mean[i], r = rstd[i];
    // dnorm = dy * w; dx = r * (dnorm - mean(dnorm) - xhat * mean(dnorm * xhat))
    S a = 0, b = 0;
    for (int c = 0; c < C; ++c) {
      const S xhat = (x[c] - m) * r, dn = dy[c] * w[c];
      a += dn;
      b += dn * xhat;
    }
    a /= S(C);
    b /= S(C);
    for (int c = 0; c < C; ++c) {
      const S xhat = (x[c] - m) * r;
      dx[c] += r * (dy[c] * w[c] - a - xhat * b);
    }
  }
  if (mode == GradientMode::Ignore) return;
  // Parameter gradient: a serial sum over rows in a fixed order (deterministic).
  Eigen::Matrix<S, Eigen::Dynamic, 1> g = Eigen::Matrix<S, Eigen::Dynamic, 1>::Zero(C);
  for (int i = 0; i < N; ++i) {
    const S* x = inp + static_cast<int64_t>(i) * C;
    const S* dy = dout + static_cast<int64_t>(i) * C;
    for (int c = 0; c < C; ++c) g[c] += dy[c] * (x[c] - mean[i]) * rstd[i];
  }
  apply_grad(VecMap<S>(dw, C), g, mode);
}

template <class S>
void gelu_forward(S* out, const S* inp, int64_t n) {
  const S k = S(0.70710678118654752440);
#pragma omp parallel for schedule(static) if (n > 262144)
  for (int64_t i = 0; i < n; ++i) out[i] = S(0.5) * inp[i] * (S(1) + std::erf(inp[i] * k));
}

template <class S>
void gelu_backward(S* dinp, const S* inp, const S* dout, int64_t n) {
  const S k = S(0.70710678118654752440), c = S(0.39894228040143267794);  // 1/sqrt(2), 1/sqrt(2 pi)
#pragma omp parallel for schedule(static) if (n > 262144)
  for (int64_t i = 0; i < n; ++i) {
    const S x = inp[i];
    const S d = S(0.5) * (S(1) + std::erf(x * k)) + x * c * std::exp(S(-0.5) * x * x);
    dinp[i] += d * dout[i];
  }
}

template <class S>
void attention_forward(S* out, S* att, const S* qkv, const S* att_mask, int B, int T, int C, int NH) {
  const int hd = C / NH;
  const S scale = S(1) / std::sqrt(S(hd));
#pragma omp parallel for schedule(static) if (B * NH > 1 && double(B) * T * T * C > 1e6)
  for (int bh = 0; bh < B * NH; ++bh) {
    const int b = bh / NH, h = bh % NH;
    const S* base = qkv + static_cast<int64_t>(b) * T * 3 * C;
    CSMap<S> Q(base + h * hd, T, hd, Stride(3 * C)), K(base + C + h * hd, T, hd, Stride(3 * C)),
        V(base + 2 * C + h * hd, T, hd, Stride(3 * C));
    Map<S> P(att + static_cast<int64_t>(bh) * T * T, T, T);
    P.noalias() = (Q * K.transpose()) * scale;
    for (int i = 0; i < T; ++i) {
      const S mx = P.row(i).maxCoeff();
      P.row(i) = (P.row(i).array() - mx).exp();
      P.row(i) /= P.row(i).sum();
    }
    SMap<S> Y(out + static_cast<int64_t>(b) * T * C + h * hd, T, hd, Stride(C));
    if (att_mask) Y.noalias() = P.cwiseProduct(CMap<S>(att_mask + static_cast<int64_t>(bh) * T * T, T, T)) * V;
    else Y.noalias() = P * V;
  }
}

template <class S>
void attention_backward(S* dqkv, const S* dout, const S* qkv, const S* att, const S* att_mask, int B, int T, int C, int NH) {
  const int hd = C / NH;
  const S scale = S(1) / std::sqrt(S(hd));
#pragma omp parallel for schedule(static) if (B * NH > 1 && double(B) * T * T * C > 1e6)
  for (int bh = 0; bh < B * NH; ++bh) {
    const int b = bh / NH, h = bh % NH;
    const S* base = qkv + static_cast<int64_t>(b) * T * 3 * C;
    S* dbase = dqkv + static_cast<int64_t>(b) * T * 3 * C;
    CSMap<S> Q(base + h * hd, T, hd, Stride(3 * C)), K(base + C + h * hd, T, hd, Stride(3 * C)),
        V(base + 2 * C + h * hd, T, hd, Stride(3 * C));
    SMap<S> dQ(dbase + h * hd, T, hd, Stride(3 * C)), dK(dbase + C + h * hd, T, hd, Stride(3 * C)),
        dV(dbase + 2 * C + h * hd, T, hd, Stride(3 * C));
    CSMap<S> dY(dout + static_cast<int64_t>(b) * T * C + h * hd, T, hd, Stride(C));
    CMap<S> P(att + static_cast<int64_t>(bh) * T * T, T, T);
    MatR<S> dP = dY * V.transpose();  // gradient w.r.t. the (masked) probabilities
    if (att_mask) {
      CMap<S> M(att_mask + static_cast<int64_t>(bh) * T * T, T, T);
      dV.noalias() += P.cwiseProduct(M).transpose() * dY;
      dP = dP.cwiseProduct(M);
    } else {
      dV.noalias() += P.transpose() * dY;
    }
    // softmax backward, row by row: dS = P * (dP - sum(dP * P))
    for (int i = 0; i < T; ++i) {
      const S dot = dP.row(i).dot(P.row(i));
      dP.row(i) = P.row(i).cwiseProduct((dP.row(i).array() - dot).matrix());
    }
    dQ.noalias() += (dP * K) * scale;
    dK.noalias() += (dP.transpose() * Q) * scale;
  }
}

template <class S>
void dropout_mask(S* mask, int64_t n, double p, uint64_t seed, uint32_t stream, uint32_t site, int64_t first) {
  const S keep = S(1.0 / (1.0 - p));
  const PhiloxKey key{{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)}};
#pragma omp parallel for schedule(static) if (n > 262144)
  for (int64_t j = first / 4; j < (first + n + 3) / 4; ++j) {
    S v[4];
    dropout_counter(key, stream, site, j, p, keep, v);
    for (int q = 0; q < 4; ++q) {
      const int64_t i = 4 * j + q - first;
      if (i >= 0 && i < n) mask[i] = v[q];
    }
  }
}

template <class S>
void dropout_forward(S* out, const S* inp, const S* mask, int64_t n) {
  for (int64_t i = 0; i < n; ++i) out[i] = inp[i] * mask[i];
}
template <class S>
void dropout_backward(S* dinp, const S* dout, const S* mask, int64_t n) {
  for (int64_t i = 0; i < n; ++i) dinp[i] += dout[i] * mask[i];
}

#define MISO_NN_LAYERS_INSTANTIATE(S)                                                                              \
  template void linear_forward<S>(S*, const S*, const S*, const S*, int, int, int);                               \
  template void linear_backward<S>(S*, S*, S*, const S*, const S*, const S*, int, int, int, GradientMode);        \
  template void layernorm_forward<S>(S*, S*, S*, const S*, const S*, int, int);                                   \
  template void layernorm_backward<S>(S*, S*, const S*, const S*, const S*, const S*, const S*, int, int, GradientMode); \
  template void gelu_forward<S>(S*, const S*, int64_t);                                                           \
  template void gelu_backward<S>(S*, const S*, const S*, int64_t);                                                \
  template void attention_forward<S>(S*, S*, const S*, const S*, int, int, int, int);                             \
  template void attention_backward<S>(S*, const S*, const S*, const S*, const S*, int, int, int, int);            \
  template void dropout_mask<S>(S*, int64_t, double, uint64_t, uint32_t, uint32_t, int64_t);                     \
  template void dropout_forward<S>(S*, const S*, const S*, int64_t);                                              \
  template void dropout_backward<S>(S*, const S*, const S*, int64_t);
MISO_NN_LAYERS_INSTANTIATE(float)
MISO_NN_LAYERS_INSTANTIATE(double)

}  // namespace miso::nn
