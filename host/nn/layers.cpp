// Reference implementations of the Transformer's layers; see layers.hpp.
// Threading is ours, not Eigen's: Eigen's own GEMM threading (which starts a team for products as
// small as 40 x 64 x 192 and costs milliseconds on a loaded 2-core machine) is off in this file, and
// large products are split by rows of the output into parts run on miso::parallel_chunks (the pool
// with no team barrier, miso/parallel.hpp). The split depends only on the sizes and the thread
// count, never on which thread runs a part, so results are reproducible.
//
// The forward is batch-invariant: a row's outputs are the same bits whatever the batch size, the
// row's position in the batch, the thread that computes it or the address of its data. Eigen's
// products and reductions are not (its GEMM takes other kernels for remainder rows and tiny sizes,
// a matrix-vector product for one row, and its vectorized row reductions and exp peel scalar
// elements up to an aligned address), so the forward's products are our own packet kernel,
// invariant_gemm (the linear layers, q k^T and attention times v): it sums each output element over
// the inner index in increasing order, acc = pmadd(a_k, b_k, acc) from 0, in one SIMD lane, with no
// scalar remainder path (the columns are padded to whole packets); softmax takes exp of every
// element in packets and sums in index order.
// The backward keeps Eigen's products (it need not be invariant: a training step sums over the batch).
#define EIGEN_DONT_PARALLELIZE
#include "host/nn/layers.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <type_traits>
#include <vector>

#include "host/nn/cpu_kernels.hpp"
#include "kernels/common/dropout.hpp"
#include "miso/error.hpp"
#include "miso/parallel.hpp"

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

// Parts of a product with `rows` output rows and `work` multiply-adds: one (serial) when small.
int team_size(int64_t rows, double work) {
  if (work < 2e6 || rows < 16) return 1;
  return std::max(1, std::min<int>(miso::parallel_threads(), static_cast<int>(rows / 8)));
}
// Parts of a forward product (rows independent): 8-row blocks, at most four per thread, above the
// same size as team_size (smaller products lost on 2 threads, idle, in bench/results/
// 2026-12-18_cpu_parallel_pool.md: a B = 1 forward of 40 rows took 1.23 ms on 2 threads vs 1.04 on 1).
int forward_parts(int64_t rows, double work) {
  const int threads = miso::parallel_threads();
  if (threads == 1 || work < 2e6 || rows < 16) return 1;
  return static_cast<int>(std::min<int64_t>((rows + 7) / 8, 4 * threads));
}
// body(begin, end) over [0, n) in `parts` contiguous ranges, shared on the pool when parts > 1.
template <class Body>
void for_ranges(int64_t n, int parts, const Body& body) {
  if (parts <= 1 || n <= 1) {
    body(int64_t(0), n);
    return;
  }
  miso::parallel_chunks(parts, [&](int64_t i) { body(n * i / parts, n * (i + 1) / parts); });
}
// The parts of an elementwise or row loop: the threads when `big`, else one.
int parts_if(bool big) { return big ? miso::parallel_threads() : 1; }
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

// ---- Batch-invariant products -------------------------------------------------------------------
template <class S> using Packet = typename Eigen::internal::packet_traits<S>::type;
template <class S> constexpr int kPacket = Eigen::internal::unpacket_traits<Packet<S>>::size;
// Padding of the products' output columns: whole packets, for float whole AVX vectors (either set of kernels).
template <class S> constexpr int kPad = std::is_same_v<S, float> ? kFloatPad : kPacket<S>;
template <class S> int padded(int n) { return (n + kPad<S> - 1) / kPad<S> * kPad<S>; }
// Whether this call runs host/nn/cpu_kernels.cpp's AVX2 set (float only; double is always generic).
template <class S> bool avx2_set() {
  if constexpr (std::is_same_v<S, float>) return cpu_kernels() == CpuKernels::Avx2Fma;
  return false;
}

// MR rows x NB packets of C = A B: A (MR, depth) with row stride lda, B (depth, NB packets) with row
// stride ldb (whole packets, padded); c (MR, NB packets) with row stride ldc receives the sums.
template <class S, int MR, int NB>
void gemm_tile(const S* a, int64_t lda, const S* b, int64_t ldb, int depth, S* c, int64_t ldc) {
  using P = Packet<S>;
  constexpr int PS = kPacket<S>;
  // The loops over r and j unrolled before GCC's scalar replacement, which otherwise keeps acc in
  // memory and stores every accumulator on every k (host/nn/cpu_kernels.cpp's tile, the same).
  P acc[MR][NB];
#pragma GCC unroll 4
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int j = 0; j < NB; ++j) acc[r][j] = Eigen::internal::pset1<P>(S(0));
  for (int k = 0; k < depth; ++k) {
    P w[NB];
#pragma GCC unroll 4
    for (int j = 0; j < NB; ++j) w[j] = Eigen::internal::ploadu<P>(b + k * ldb + j * PS);
#pragma GCC unroll 4
    for (int r = 0; r < MR; ++r) {
      const P x = Eigen::internal::pset1<P>(a[r * lda + k]);
#pragma GCC unroll 4
      for (int j = 0; j < NB; ++j) acc[r][j] = Eigen::internal::pmadd(x, w[j], acc[r][j]);
    }
  }
#pragma GCC unroll 4
  for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
    for (int j = 0; j < NB; ++j) Eigen::internal::pstoreu(c + r * ldc + j * PS, acc[r][j]);
}

// The last np < NB packets of a row block (np = NB - 1, ..., 1), then all of them for MR rows.
template <class S, int MR, int NB>
void gemm_packets(int np, const S* a, int64_t lda, const S* b, int64_t ldb, int depth, S* c, int64_t ldc) {
  if constexpr (NB > 0) {
    if (np == NB) gemm_tile<S, MR, NB>(a, lda, b, ldb, depth, c, ldc);
    else gemm_packets<S, MR, NB - 1>(np, a, lda, b, ldb, depth, c, ldc);
  }
}
constexpr int kTileRows = 3, kTilePackets = 4;  // 12 accumulators (fastest here of the shapes tried)
template <class S, int MR>
void gemm_rows(const S* a, int64_t lda, const S* b, int64_t ldb, int depth, int cols_padded, S* c, int64_t ldc) {
  constexpr int PS = kPacket<S>, NB = kTilePackets;
  int j = 0;
  for (; j + NB * PS <= cols_padded; j += NB * PS) gemm_tile<S, MR, NB>(a, lda, b + j, ldb, depth, c + j, ldc);
  gemm_packets<S, MR, NB - 1>((cols_padded - j) / PS, a, lda, b + j, ldb, depth, c + j, ldc);
}
// The last m < kTileRows rows.
template <class S, int MR>
void gemm_last_rows(int m, const S* a, int64_t lda, const S* b, int64_t ldb, int depth, int cols_padded, S* c, int64_t ldc) {
  if constexpr (MR > 0) {
    if (m == MR) gemm_rows<S, MR>(a, lda, b, ldb, depth, cols_padded, c, ldc);
    else gemm_last_rows<S, MR - 1>(m, a, lda, b, ldb, depth, cols_padded, c, ldc);
  }
}

// C (rows, padded(cols)) = A (rows, depth) B (depth, padded(cols)); B and C padded to whole packets.
// Every element of C is the same sequence of lane operations whatever `rows` and wherever its row is.
template <class S>
void invariant_gemm(const S* a, int64_t lda, const S* b, int64_t ldb, int depth, int cols, S* c, int64_t ldc, int64_t rows) {
  if constexpr (std::is_same_v<S, float>) {
    if (avx2_set<S>()) return avx2::gemm(a, lda, b, ldb, depth, cols, c, ldc, rows);
  }
  constexpr int MR = kTileRows;
  const int cp = padded<S>(cols);
  int64_t r = 0;
  for (; r + MR <= rows; r += MR) gemm_rows<S, MR>(a + r * lda, lda, b, ldb, depth, cp, c + r * ldc, ldc);
  gemm_last_rows<S, MR - 1>(static_cast<int>(rows - r), a + r * lda, lda, b, ldb, depth, cp, c + r * ldc, ldc);
}

// w (OC, IC) -> wt (IC, ocp) for o < OC: PS x PS blocks through packet transposes (element by element,
// a forward that repacks every weight on every call spent about a tenth of a B = 1 forward here), the
// edges element by element.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wignored-attributes"  // PacketBlock<__m128>: the vector type's attributes, as inside Eigen
template <class S>
void pack_transposed(const S* w, int OC, int IC, S* wt, int ocp) {
  using P = Packet<S>;
  constexpr int PS = kPacket<S>;
  const int ob = OC / PS * PS, kb = IC / PS * PS;
  if constexpr (std::is_same_v<S, float>) {
    if (avx2_set<S>()) {  // the same values, by 8 x 8 transposes
      avx2::pack_transposed(w, OC, IC, wt, ocp);
      return;
    }
  }
  for (int o = 0; o < ob; o += PS)
    for (int k = 0; k < kb; k += PS) {
      Eigen::internal::PacketBlock<P, PS> blk;
      for (int i = 0; i < PS; ++i) blk.packet[i] = Eigen::internal::ploadu<P>(w + static_cast<size_t>(o + i) * IC + k);
      Eigen::internal::ptranspose(blk);
      for (int i = 0; i < PS; ++i) Eigen::internal::pstoreu(wt + static_cast<size_t>(k + i) * ocp + o, blk.packet[i]);
    }
  for (int o = 0; o < OC; ++o)
    for (int k = o < ob ? kb : 0; k < IC; ++k) wt[static_cast<size_t>(k) * ocp + o] = w[static_cast<size_t>(o) * IC + k];
}
#pragma GCC diagnostic pop

}  // namespace

template <class S>
int linear_packed_stride(int OC) {
  return padded<S>(OC);
}

template <class S>
void linear_pack_weight(S* wt, const S* w, int OC, int IC) {
  const int ocp = padded<S>(OC);
  for (int k = 0; k < IC; ++k) std::fill(wt + static_cast<size_t>(k) * ocp + OC, wt + static_cast<size_t>(k + 1) * ocp, S(0));
  pack_transposed(w, OC, IC, wt, ocp);
}

template <class S>
void linear_forward(S* out, const S* inp, const S* w, const S* b, int N, int IC, int OC) {
  if (N <= 0) return;
  std::vector<S> wt(static_cast<size_t>(IC) * padded<S>(OC));
  linear_pack_weight(wt.data(), w, OC, IC);
  linear_forward_packed(out, inp, wt.data(), b, N, IC, OC);
}

template <class S>
void linear_forward_packed(S* out, const S* inp, const S* wt, const S* b, int N, int IC, int OC) {
  if (N <= 0) return;
  const int ocp = padded<S>(OC);
  // Rows are independent (the product is batch-invariant), so the forward splits finer than the
  // backward: blocks of 8 rows claimed one by one, so that the caller takes the blocks of a worker
  // the OS has not scheduled.
  const int nt = forward_parts(N, double(N) * IC * OC);
  miso::parallel_chunks(nt, [&](int64_t part) {
    int64_t r0, r1;
    split(N, static_cast<int>(part), nt, &r0, &r1);
    if (ocp == OC) {  // whole vectors: the kernel writes out's rows itself
      invariant_gemm(inp + r0 * IC, IC, wt, ocp, IC, OC, out + r0 * OC, OC, r1 - r0);
      if (b)
        for (int64_t r = r0; r < r1; ++r)
          for (int o = 0; o < OC; ++o) out[r * OC + o] += b[o];
      return;
    }
    // Otherwise blocks of rows through a padded buffer (out has OC columns, the kernel writes whole packets).
    constexpr int64_t kRows = 64;
    std::vector<S> buf(static_cast<size_t>(std::min<int64_t>(kRows, std::max<int64_t>(r1 - r0, 0))) * ocp);
    for (int64_t q = r0; q < r1; q += kRows) {
      const int64_t n = std::min(kRows, r1 - q);
      invariant_gemm(inp + q * IC, IC, wt, ocp, IC, OC, buf.data(), ocp, n);
      for (int64_t i = 0; i < n; ++i) {
        S* y = out + (q + i) * OC;
        const S* acc = buf.data() + i * ocp;
        if (b) for (int o = 0; o < OC; ++o) y[o] = acc[o] + b[o];
        else std::copy(acc, acc + OC, y);
      }
    }
  });
}

template <class S>
void linear_backward(S* dinp, S* dw, S* db, const S* dout, const S* inp, const S* w, int N, int IC, int OC, GradientMode mode) {
  const int nt = team_size(N, double(N) * IC * OC);
  miso::parallel_chunks(nt, [&](int64_t part) {
    const int i = static_cast<int>(part), n = nt;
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
  });
}

template <class S>
void layernorm_forward(S* out, S* mean, S* rstd, const S* inp, const S* w, int N, int C) {
  const S eps = S(1e-5);
  const bool use_avx2 = avx2_set<S>();
  for_ranges(N, parts_if(N > 2048), [&](int64_t i0, int64_t i1) {
    if constexpr (std::is_same_v<S, float>) {
      if (use_avx2) return avx2::layernorm_rows(out + i0 * C, mean + i0, rstd + i0, inp + i0 * C, w, i1 - i0, C);
    }
    for (int64_t i = i0; i < i1; ++i) {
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
  });
}

template <class S>
void layernorm_backward(S* dinp, S* dw, const S* dout, const S* inp, const S* w, const S* mean, const S* rstd, int N, int C,
                        GradientMode mode) {
  for_ranges(N, parts_if(N > 2048), [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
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
  });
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
  const bool use_avx2 = avx2_set<S>();
  for_ranges(n, parts_if(n > 262144), [&](int64_t i0, int64_t i1) {
    if constexpr (std::is_same_v<S, float>) {
      if (use_avx2) return avx2::gelu(out + i0, inp + i0, i1 - i0);
    }
    for (int64_t i = i0; i < i1; ++i) out[i] = S(0.5) * inp[i] * (S(1) + std::erf(inp[i] * k));
  });
}

template <class S>
void gelu_backward(S* dinp, const S* inp, const S* dout, int64_t n) {
  const S k = S(0.70710678118654752440), c = S(0.39894228040143267794);  // 1/sqrt(2), 1/sqrt(2 pi)
  for_ranges(n, parts_if(n > 262144), [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const S x = inp[i];
      const S d = S(0.5) * (S(1) + std::erf(x * k)) + x * c * std::exp(S(-0.5) * x * x);
      dinp[i] += d * dout[i];
    }
  });
}

namespace {
// One head of one batch item, query rows [t0, t1): the rows of att and out those queries own. Each
// row is the same operations whichever rows are asked for (the products are row-invariant).
// Buffers: K^T (hd, Tp), V (T, hdp), scores (T, Tp), masked probabilities (T, Tp), y (T, hdp),
// padded to whole packets.
template <class S>
struct AttentionBuffers {
  int T = -1, hd = -1;
  std::vector<S> kt, v, sc, pm, y;
};
// This thread's buffers for (T, hd), kept from call to call (a banded forward calls attention once
// per layer and band); zeroed when the shape changes, so the padding reads as before: zero.
template <class S>
AttentionBuffers<S>& attention_buffers(int T, int hd) {
  thread_local AttentionBuffers<S> buf;
  if (buf.T != T || buf.hd != hd) {
    buf.T = T;
    buf.hd = hd;
    buf.kt.assign(static_cast<size_t>(hd) * padded<S>(T), S(0));
    buf.v.assign(static_cast<size_t>(T) * padded<S>(hd), S(0));
    buf.sc.assign(static_cast<size_t>(T) * padded<S>(T), S(0));
    buf.pm.assign(static_cast<size_t>(T) * padded<S>(T), S(0));
    buf.y.assign(static_cast<size_t>(T) * padded<S>(hd), S(0));
  }
  return buf;
}
template <class S>
void attention_head(S* out, S* att, const S* qkv, const S* att_mask, int b, int h, int t0, int t1, int T, int C, int NH,
                    AttentionBuffers<S>& buf) {
  using P = Packet<S>;
  constexpr int PS = kPacket<S>;
  const int hd = C / NH, Tp = padded<S>(T), hdp = padded<S>(hd), rows = t1 - t0;
  const S scale = S(1) / std::sqrt(S(hd));
  const int64_t bh = static_cast<int64_t>(b) * NH + h;
  const S* base = qkv + static_cast<int64_t>(b) * T * 3 * C;
  const S* Q = base + static_cast<int64_t>(t0) * 3 * C + h * hd;
  for (int j = 0; j < T; ++j) {
    const S* kj = base + static_cast<int64_t>(j) * 3 * C + C + h * hd;
    for (int d = 0; d < hd; ++d) buf.kt[static_cast<size_t>(d) * Tp + j] = kj[d];
    std::copy(kj + C, kj + C + hd, buf.v.data() + static_cast<size_t>(j) * hdp);
  }
  // scores = (Q K^T) * scale, then softmax by rows: exp in packets over the whole padded row
  // (the padding's values are never read), max and sum in index order.
  invariant_gemm(Q, 3 * C, buf.kt.data(), Tp, hd, T, buf.sc.data(), Tp, rows);
  for (int i = 0; i < rows; ++i) {
    const int64_t row = bh * T * T + static_cast<int64_t>(t0 + i) * T;  // of att and att_mask
    S* s = buf.sc.data() + static_cast<size_t>(i) * Tp;
    S* prow = att + row;
    S* mrow = buf.pm.data() + static_cast<size_t>(i) * Tp;
    const S* mask = att_mask ? att_mask + row : nullptr;
    if constexpr (std::is_same_v<S, float>) {
      if (avx2_set<S>()) {
        avx2::softmax_row(s, T, scale, prow, mrow, mask);
        continue;
      }
    }
    for (int j = 0; j < T; ++j) s[j] *= scale;
    S mx = s[0];
    for (int j = 1; j < T; ++j) mx = std::max(mx, s[j]);
    for (int j = 0; j < T; ++j) s[j] -= mx;
    for (int j = T; j < Tp; ++j) s[j] = S(0);
    for (int j = 0; j < Tp; j += PS) Eigen::internal::pstoreu(s + j, Eigen::internal::pexp(Eigen::internal::ploadu<P>(s + j)));
    S sum = 0;
    for (int j = 0; j < T; ++j) sum += s[j];
    for (int j = 0; j < T; ++j) {
      prow[j] = s[j] / sum;
      mrow[j] = mask ? prow[j] * mask[j] : prow[j];
    }
  }
  // y = (P .* mask) V
  invariant_gemm(buf.pm.data(), Tp, buf.v.data(), hdp, T, hd, buf.y.data(), hdp, rows);
  S* Y = out + (static_cast<int64_t>(b) * T + t0) * C + h * hd;
  for (int i = 0; i < rows; ++i)
    std::copy(buf.y.data() + static_cast<size_t>(i) * hdp, buf.y.data() + static_cast<size_t>(i) * hdp + hd, Y + static_cast<int64_t>(i) * C);
}
}  // namespace

template <class S>
void attention_forward(S* out, S* att, const S* qkv, const S* att_mask, int B, int T, int C, int NH) {
  for_ranges(B * NH, parts_if(B * NH > 1 && double(B) * T * T * C > 1e6), [&](int64_t bh0, int64_t bh1) {
    AttentionBuffers<S>& buf = attention_buffers<S>(T, C / NH);
    for (int bh = static_cast<int>(bh0); bh < bh1; ++bh) attention_head(out, att, qkv, att_mask, bh / NH, bh % NH, 0, T, T, C, NH, buf);
  });
}

template <class S>
void attention_forward_rows(S* out, S* att, const S* qkv, int B, int T, int C, int NH, int64_t r0, int64_t r1) {
  MISO_CHECK(0 <= r0 && r0 <= r1 && r1 <= static_cast<int64_t>(B) * T, "attention_forward_rows: rows [", r0, ", ", r1,
             ") outside the batch's ", static_cast<int64_t>(B) * T);
  AttentionBuffers<S>& buf = attention_buffers<S>(T, C / NH);
  for (int64_t r = r0; r < r1;) {  // the rows of one batch item at a time
    const int b = static_cast<int>(r / T), t0 = static_cast<int>(r - static_cast<int64_t>(b) * T);
    const int t1 = static_cast<int>(std::min<int64_t>(T, r1 - static_cast<int64_t>(b) * T));
    for (int h = 0; h < NH; ++h) attention_head(out, att, qkv, static_cast<const S*>(nullptr), b, h, t0, t1, T, C, NH, buf);
    r += t1 - t0;
  }
}

template <class S>
void attention_backward(S* dqkv, const S* dout, const S* qkv, const S* att, const S* att_mask, int B, int T, int C, int NH) {
  const int hd = C / NH;
  const S scale = S(1) / std::sqrt(S(hd));
  for_ranges(B * NH, parts_if(B * NH > 1 && double(B) * T * T * C > 1e6), [&](int64_t bh0, int64_t bh1) {
    for (int bh = static_cast<int>(bh0); bh < bh1; ++bh) {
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
  });
}

template <class S>
void dropout_mask(S* mask, int64_t n, double p, uint64_t seed, uint32_t stream, uint32_t site, int64_t first) {
  const S keep = S(1.0 / (1.0 - p));
  const PhiloxKey key{{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)}};
  const int64_t j0 = first / 4, j1 = (first + n + 3) / 4;
  for_ranges(j1 - j0, parts_if(n > 262144), [&](int64_t a, int64_t b) {
    for (int64_t j = j0 + a; j < j0 + b; ++j) {
      S v[4];
      dropout_counter(key, stream, site, j, p, keep, v);
      for (int q = 0; q < 4; ++q) {
        const int64_t i = 4 * j + q - first;
        if (i >= 0 && i < n) mask[i] = v[q];
      }
    }
  });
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
  template int linear_packed_stride<S>(int);                                                                      \
  template void linear_pack_weight<S>(S*, const S*, int, int);                                                    \
  template void linear_forward_packed<S>(S*, const S*, const S*, const S*, int, int, int);                        \
  template void linear_backward<S>(S*, S*, S*, const S*, const S*, const S*, int, int, int, GradientMode);        \
  template void layernorm_forward<S>(S*, S*, S*, const S*, const S*, int, int);                                   \
  template void layernorm_backward<S>(S*, S*, const S*, const S*, const S*, const S*, const S*, int, int, GradientMode); \
  template void gelu_forward<S>(S*, const S*, int64_t);                                                           \
  template void gelu_backward<S>(S*, const S*, const S*, int64_t);                                                \
  template void attention_forward<S>(S*, S*, const S*, const S*, int, int, int, int);                             \
  template void attention_forward_rows<S>(S*, S*, const S*, int, int, int, int, int64_t, int64_t);               \
  template void attention_backward<S>(S*, const S*, const S*, const S*, const S*, int, int, int, int);            \
  template void dropout_mask<S>(S*, int64_t, double, uint64_t, uint32_t, uint32_t, int64_t);                     \
  template void dropout_forward<S>(S*, const S*, const S*, int64_t);                                              \
  template void dropout_backward<S>(S*, const S*, const S*, int64_t);
MISO_NN_LAYERS_INSTANTIATE(float)
MISO_NN_LAYERS_INSTANTIATE(double)

}  // namespace miso::nn
