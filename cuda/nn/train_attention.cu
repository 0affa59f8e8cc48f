// Multi-head attention on the GPU (cuda/nn/train_layers.h): one block per (b, h), that head's rows
// and T x T tiles in shared memory. Must match host/nn/layers.cpp; tested in
// tests/cuda/train_layers_test.cpp.
#include <cmath>

#include "cuda/nn/train_common.cuh"

namespace miso::cuda::train {

// ---- attention: one block per (b, h); that head's q, k, v (and dout) rows and its T x T tiles sit in
// shared memory. T x hd tiles have row stride hd + 1 so that threads walking rows j (q k^T, dout v^T)
// hit different banks; T x T tiles are read along rows or broadcast. ----
constexpr int kAttThreads = 256, kAttMaxT = 64, kAttMaxHd = 128;

template <class S>
size_t attention_forward_smem(int T, int hd) { return sizeof(S) * (3 * static_cast<size_t>(T) * (hd + 1) + static_cast<size_t>(T) * T); }
template <class S>
size_t attention_backward_smem(int T, int hd, bool mask) {
  return sizeof(S) * (4 * static_cast<size_t>(T) * (hd + 1) + (mask ? 3 : 2) * static_cast<size_t>(T) * T);
}

void check_attention(const char* what, int B, int T, int C, int NH) {
  MISO_CHECK(B >= 0 && T > 0 && C > 0 && NH > 0, what, ": need B >= 0 and T, C, NH > 0 (got B ", B, ", T ", T, ", C ", C, ", NH ", NH, ")");
  MISO_CHECK(C % NH == 0, what, ": C = ", C, " is not divisible by NH = ", NH);
  MISO_CHECK(T <= kAttMaxT, what, ": T = ", T, " above the kernel's limit of ", kAttMaxT, " tokens");
  MISO_CHECK(C / NH <= kAttMaxHd, what, ": head dimension C / NH = ", C / NH, " above the kernel's limit of ", kAttMaxHd);
}
// Opts the kernel in to more than the default 48 KiB of dynamic shared memory when it needs it.
template <class K>
void prepare_smem(K kernel, size_t bytes, const char* what, int T, int hd) {
  int dev = 0, optin = 0;
  MISO_CUDA_CHECK(cudaGetDevice(&dev));
  MISO_CUDA_CHECK(cudaDeviceGetAttribute(&optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, dev));
  MISO_CHECK(bytes <= static_cast<size_t>(optin), what, ": T = ", T, ", head dimension ", hd, " need ", bytes,
             " bytes of shared memory per block; the device allows ", optin);
  if (bytes > 48 * 1024) MISO_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, static_cast<int>(bytes)));
}

template <class S>
__global__ void __launch_bounds__(kAttThreads) attention_forward_kernel(S* out, S* att, const S* qkv, const S* mask, int T, int C, int NH,
                                                                        S scale) {
  extern __shared__ __align__(16) unsigned char att_smem[];
  const int hd = C / NH, hdp = hd + 1;
  const int bh = blockIdx.x, b = bh / NH, h = bh % NH;
  S* q = reinterpret_cast<S*>(att_smem);
  S* k = q + T * hdp;
  S* v = k + T * hdp;
  S* p = v + T * hdp;  // (T, T)
  const S* base = qkv + static_cast<int64_t>(b) * T * 3 * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int t = idx / hd, d = idx % hd;
    const S* row = base + static_cast<int64_t>(t) * 3 * C;
    q[t * hdp + d] = row[d];
    k[t * hdp + d] = row[C + d];
    v[t * hdp + d] = row[2 * C + d];
  }
  __syncthreads();
  for (int idx = threadIdx.x; idx < T * T; idx += blockDim.x) {
    const int i = idx / T, j = idx % T;
    S dot = 0;
    for (int d = 0; d < hd; ++d) dot += q[i * hdp + d] * k[j * hdp + d];
    p[idx] = dot * scale;
  }
  __syncthreads();
  // Softmax, one warp per row (the row max subtracted, as the CPU); att gets the probabilities, p the
  // masked ones that multiply v.
  const int lane = threadIdx.x % 32, warp = threadIdx.x / 32, nwarps = blockDim.x / 32;
  S* att_bh = att + static_cast<int64_t>(bh) * T * T;
  const S* m_bh = mask ? mask + static_cast<int64_t>(bh) * T * T : nullptr;
  for (int i = warp; i < T; i += nwarps) {
    S* row = p + i * T;
    S mx = row[0];
    for (int j = lane; j < T; j += 32) mx = row[j] > mx ? row[j] : mx;
    mx = warp_max(mx);
    S sum = 0;
    for (int j = lane; j < T; j += 32) {
      const S e = dev_exp(row[j] - mx);
      row[j] = e;
      sum += e;
    }
    sum = warp_sum(sum);
    for (int j = lane; j < T; j += 32) {
      const S pr = row[j] / sum;
      att_bh[i * T + j] = pr;
      row[j] = m_bh ? pr * m_bh[i * T + j] : pr;
    }
  }
  __syncthreads();
  S* ob = out + static_cast<int64_t>(b) * T * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int i = idx / hd, d = idx % hd;
    S y = 0;
    for (int j = 0; j < T; ++j) y += p[i * T + j] * v[j * hdp + d];
    ob[static_cast<int64_t>(i) * C + d] = y;
  }
}

template <class S>
__global__ void __launch_bounds__(kAttThreads) attention_backward_kernel(S* dqkv, const S* dout, const S* qkv, const S* att, const S* mask,
                                                                         int T, int C, int NH, S scale) {
  extern __shared__ __align__(16) unsigned char att_smem[];
  const int hd = C / NH, hdp = hd + 1;
  const int bh = blockIdx.x, b = bh / NH, h = bh % NH;
  S* q = reinterpret_cast<S*>(att_smem);
  S* k = q + T * hdp;
  S* v = k + T * hdp;
  S* dy = v + T * hdp;
  S* p = dy + T * hdp;  // (T, T) probabilities
  S* ds = p + T * T;    // (T, T) gradient w.r.t. the masked probabilities, then w.r.t. the scores
  S* mk = ds + T * T;   // (T, T) dropout multipliers, when mask
  const S* base = qkv + static_cast<int64_t>(b) * T * 3 * C + h * hd;
  const S* dyb = dout + static_cast<int64_t>(b) * T * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int t = idx / hd, d = idx % hd;
    const S* row = base + static_cast<int64_t>(t) * 3 * C;
    q[t * hdp + d] = row[d];
    k[t * hdp + d] = row[C + d];
    v[t * hdp + d] = row[2 * C + d];
    dy[t * hdp + d] = dyb[static_cast<int64_t>(t) * C + d];
  }
  const S* att_bh = att + static_cast<int64_t>(bh) * T * T;
  for (int idx = threadIdx.x; idx < T * T; idx += blockDim.x) {
    p[idx] = att_bh[idx];
    if (mask) mk[idx] = mask[static_cast<int64_t>(bh) * T * T + idx];
  }
  __syncthreads();
  // dP = dY V^T (then times the mask); dV += (P * M)^T dY. Independent: one phase.
  for (int idx = threadIdx.x; idx < T * T; idx += blockDim.x) {
    const int i = idx / T, j = idx % T;
    S dot = 0;
    for (int d = 0; d < hd; ++d) dot += dy[i * hdp + d] * v[j * hdp + d];
    ds[idx] = mask ? dot * mk[idx] : dot;
  }
  S* db = dqkv + static_cast<int64_t>(b) * T * 3 * C + h * hd;
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int j = idx / hd, d = idx % hd;
    S acc = 0;
    for (int i = 0; i < T; ++i) acc += (mask ? p[i * T + j] * mk[i * T + j] : p[i * T + j]) * dy[i * hdp + d];
    db[static_cast<int64_t>(j) * 3 * C + 2 * C + d] += acc;
  }
  __syncthreads();
  // Softmax backward per row: dS = P * (dP - sum_j dP P).
  const int lane = threadIdx.x % 32, warp = threadIdx.x / 32, nwarps = blockDim.x / 32;
  for (int i = warp; i < T; i += nwarps) {
    S dot = 0;
    for (int j = lane; j < T; j += 32) dot += ds[i * T + j] * p[i * T + j];
    dot = warp_sum(dot);
    for (int j = lane; j < T; j += 32) ds[i * T + j] = p[i * T + j] * (ds[i * T + j] - dot);
  }
  __syncthreads();
  // dQ += (dS K) scale; dK += (dS^T Q) scale.
  for (int idx = threadIdx.x; idx < T * hd; idx += blockDim.x) {
    const int i = idx / hd, d = idx % hd;
    S aq = 0, ak = 0;
    for (int j = 0; j < T; ++j) {
      aq += ds[i * T + j] * k[j * hdp + d];
      ak += ds[j * T + i] * q[j * hdp + d];
    }
    db[static_cast<int64_t>(i) * 3 * C + d] += aq * scale;
    db[static_cast<int64_t>(i) * 3 * C + C + d] += ak * scale;
  }
}

template <class S>
void attention_forward(S* out, S* att, const S* qkv, const S* att_mask, int B, int T, int C, int NH, cudaStream_t s) {
  check_attention("cuda attention_forward", B, T, C, NH);
  const int hd = C / NH;
  const size_t smem = attention_forward_smem<S>(T, hd);
  prepare_smem(attention_forward_kernel<S>, smem, "cuda attention_forward", T, hd);
  if (B == 0) return;
  const S scale = S(1) / std::sqrt(S(hd));  // the CPU's
  attention_forward_kernel<S><<<B * NH, kAttThreads, smem, s>>>(out, att, qkv, att_mask, T, C, NH, scale);
  MISO_CUDA_CHECK_LAUNCH("attention_forward_kernel");
}

template <class S>
void attention_backward(S* dqkv, const S* dout, const S* qkv, const S* att, const S* att_mask, int B, int T, int C, int NH, cudaStream_t s) {
  check_attention("cuda attention_backward", B, T, C, NH);
  const int hd = C / NH;
  const size_t smem = attention_backward_smem<S>(T, hd, att_mask != nullptr);
  prepare_smem(attention_backward_kernel<S>, smem, "cuda attention_backward", T, hd);
  if (B == 0) return;
  const S scale = S(1) / std::sqrt(S(hd));
  attention_backward_kernel<S><<<B * NH, kAttThreads, smem, s>>>(dqkv, dout, qkv, att, att_mask, T, C, NH, scale);
  MISO_CUDA_CHECK_LAUNCH("attention_backward_kernel");
}

template void attention_forward<float>(float*, float*, const float*, const float*, int, int, int, int, cudaStream_t);
template void attention_forward<double>(double*, double*, const double*, const double*, int, int, int, int, cudaStream_t);
template void attention_backward<float>(float*, const float*, const float*, const float*, const float*, int, int, int, int,
                                        cudaStream_t);
template void attention_backward<double>(double*, const double*, const double*, const double*, const double*, int, int, int, int,
                                         cudaStream_t);

}  // namespace miso::cuda::train
