// The fused Transformer forward (cuda/nn/fused_forward.h): one block per (problem, member) runs the
// whole network: embedding + positions, n_layer x (LN1, qkv, attention, proj + residual, LN2,
// fc, exact GELU, proj + residual), decoder (+ tanh for the toy). Must agree with
// host/nn/transformer.cpp's transformer_forward (eval mode) to 1e-4 relative in float32.
#include "cuda/nn/fused_forward.h"
#include "cuda/nn/transformer_train.h"

#include <cuda_runtime.h>

#include <cmath>
#include <vector>

#include "cuda/common/check.h"
#include "host/nn/transformer.hpp"
#include "miso/error.hpp"

namespace miso::cuda {

namespace {

// Block shapes of the fused kernel: (threads per block, rows (tokens) per thread in block_linear).
// More threads with fewer rows each keep more loads in flight (the B = 1 forward waits on L2
// latency); fewer, with more rows, reuse each weight load more (large B). DeviceModel::fused_shape.
template <int Threads, int Rows>
struct FusedShape {
  static constexpr int kThreads = Threads, kRows = Rows;
};

ForwardOffsets make_offsets(const nn::TransformerConfig& c) {
  MISO_CHECK(c.n_layer <= kForwardMaxLayers, "CUDA forward: at most ", kForwardMaxLayers, " layers (got ", c.n_layer, ")");
  const nn::TransformerParamLayout p = nn::transformer_param_layout(c);
  ForwardOffsets f{};
  f.n_layer = c.n_layer; f.T = c.src_len; f.C = c.n_embd; f.NH = c.n_head; f.src_dim = c.src_dim;
  f.OUT = c.K * c.out_dim; f.output_tanh = c.output_tanh ? 1 : 0;
  f.enc_w = p.enc_w; f.enc_b = p.enc_b; f.pos = p.pos;
  for (int l = 0; l < c.n_layer; ++l) {
    const long long at = p.layer(l);
    f.ln1[l] = at + p.ln1; f.qkv[l] = at + p.qkv; f.proj[l] = at + p.proj;
    f.ln2[l] = at + p.ln2; f.fc[l] = at + p.fc; f.mlp[l] = at + p.mlp;
  }
  f.dec_w = p.dec_w; f.dec_b = p.dec_b;  // ln_f (p.lnf) is unused
  f.per_member = p.count;
  return f;
}

//! Shared-memory layout (floats): x (T, C) residual stream | ln (T, C), also attention output |
//! big: qkv (T, 3C+1) + att (NH, T, T), or fch (T, 4C). The qkv row is padded by one float so
//! that lanes reading different keys hit different banks.
struct SmemLayout {
  int ld_qkv, x, ln, qkv, att, fch, total;
};
__host__ __device__ inline SmemLayout smem_layout(int T, int C, int NH) {
  SmemLayout s;
  s.ld_qkv = 3 * C + 1;
  s.x = 0;
  s.ln = T * C;
  s.qkv = 2 * T * C;
  s.att = s.qkv + T * s.ld_qkv;
  s.fch = s.qkv;
  const int big_attn = T * s.ld_qkv + NH * T * T, big_mlp = T * 4 * C;
  s.total = s.qkv + (big_attn > big_mlp ? big_attn : big_mlp);
  return s;
}

//! Scalar path of block_linear (any IC, OC, alignment). Thread -> (output column o, kRows
//! consecutive tokens); lanes take consecutive o, so weight reads coalesce and input reads are
//! shared-memory broadcasts.
template <int kRows>
__device__ void block_linear_scalar(float* out, int ld_out, const float* in, int ld_in, const float* __restrict__ Wt,
                                    const float* __restrict__ b, int T, int IC, int OC, bool accumulate) {
  const int row_tiles = (T + kRows - 1) / kRows;
  for (int idx = threadIdx.x; idx < row_tiles * OC; idx += blockDim.x) {
    const int o = idx % OC, t0 = (idx / OC) * kRows;
    float acc[kRows];
#pragma unroll
    for (int r = 0; r < kRows; ++r) acc[r] = 0.f;
#pragma unroll 4
    for (int i = 0; i < IC; ++i) {
      const float w = __ldg(Wt + static_cast<long long>(i) * OC + o);
#pragma unroll
      for (int r = 0; r < kRows; ++r) acc[r] = __fmaf_rn(in[min(t0 + r, T - 1) * ld_in + i], w, acc[r]);
    }
    const float bias = b ? __ldg(b + o) : 0.f;
#pragma unroll
    for (int r = 0; r < kRows; ++r)
      if (t0 + r < T) {
        float* dst = out + (t0 + r) * ld_out + o;
        *dst = accumulate ? *dst + (acc[r] + bias) : acc[r] + bias;
      }
  }
}

//! out (T, OC) [ld_out] (=, or += when accumulate) in (T, IC) [ld_in] @ Wt (IC, OC) + b.
//! Vector path (IC, OC, ld_in multiples of 4, 16-byte aligned): thread -> a tile of kRows tokens x
//! 4 output columns; per 4 inputs it reads kRows float4 of activations (shared) and 4 float4 of
//! weights (global, coalesced across lanes) for 16*kRows FMAs. Otherwise the scalar path.
template <int kRows>
__device__ void block_linear(float* out, int ld_out, const float* in, int ld_in, const float* __restrict__ Wt,
                             const float* __restrict__ b, int T, int IC, int OC, bool accumulate) {
  const bool vec = (IC % 4 == 0) && (OC % 4 == 0) && (ld_in % 4 == 0) &&
                   (((reinterpret_cast<unsigned long long>(in) | reinterpret_cast<unsigned long long>(Wt)) & 15ull) == 0);
  if (!vec) {
    block_linear_scalar<kRows>(out, ld_out, in, ld_in, Wt, b, T, IC, OC, accumulate);
    return;
  }
  const int row_tiles = (T + kRows - 1) / kRows, col_tiles = OC / 4;
  for (int idx = threadIdx.x; idx < row_tiles * col_tiles; idx += blockDim.x) {
    const int o0 = (idx % col_tiles) * 4, t0 = (idx / col_tiles) * kRows;
    float acc[kRows][4];
#pragma unroll
    for (int r = 0; r < kRows; ++r)
#pragma unroll
      for (int c = 0; c < 4; ++c) acc[r][c] = 0.f;
    for (int i = 0; i < IC; i += 4) {
      float4 w[4];
#pragma unroll
      for (int ii = 0; ii < 4; ++ii) w[ii] = __ldg(reinterpret_cast<const float4*>(Wt + static_cast<long long>(i + ii) * OC + o0));
#pragma unroll
      for (int r = 0; r < kRows; ++r) {
        const float4 a = *reinterpret_cast<const float4*>(in + min(t0 + r, T - 1) * ld_in + i);
        const float av[4] = {a.x, a.y, a.z, a.w};
#pragma unroll
        for (int ii = 0; ii < 4; ++ii) {
          acc[r][0] = __fmaf_rn(av[ii], w[ii].x, acc[r][0]);
          acc[r][1] = __fmaf_rn(av[ii], w[ii].y, acc[r][1]);
          acc[r][2] = __fmaf_rn(av[ii], w[ii].z, acc[r][2]);
          acc[r][3] = __fmaf_rn(av[ii], w[ii].w, acc[r][3]);
        }
      }
    }
#pragma unroll
    for (int c = 0; c < 4; ++c) {
      const float bias = b ? __ldg(b + o0 + c) : 0.f;
#pragma unroll
      for (int r = 0; r < kRows; ++r)
        if (t0 + r < T) {
          float* dst = out + (t0 + r) * ld_out + o0 + c;
          *dst = accumulate ? *dst + (acc[r][c] + bias) : acc[r][c] + bias;
        }
    }
  }
}

//! LayerNorm without bias, eps 1e-5 (layernorm_forward): warp -> row, lanes over channels.
__device__ void block_layernorm(float* out, const float* in, const float* __restrict__ w, int T, int C) {
  const int warp = threadIdx.x / 32, lane = threadIdx.x % 32, n_warps = blockDim.x / 32;
  for (int t = warp; t < T; t += n_warps) {
    const float* x = in + t * C;
    float s = 0.f;
    for (int c = lane; c < C; c += 32) s += x[c];
    for (int o = 16; o > 0; o >>= 1) s += __shfl_xor_sync(0xffffffffu, s, o);
    const float m = s / float(C);
    float v = 0.f;
    for (int c = lane; c < C; c += 32) { const float d = x[c] - m; v += d * d; }
    for (int o = 16; o > 0; o >>= 1) v += __shfl_xor_sync(0xffffffffu, v, o);
    const float r = 1.f / sqrtf(v / float(C) + 1e-5f);
    for (int c = lane; c < C; c += 32) out[t * C + c] = (x[c] - m) * r * __ldg(w + c);
  }
}

//! Grid (B, members); block -> one problem's whole network for one member. Threads cooperate on
//! each layer (block_linear / block_layernorm mappings above); __syncthreads between layers.
template <class Shape>
__global__ void __launch_bounds__(Shape::kThreads) fused_forward_kernel(ForwardOffsets f, const float* __restrict__ params,
                                                                 const float* __restrict__ src, float* __restrict__ out,
                                                                 int members) {
  extern __shared__ float4 smem_v4[];  // float4: 16-byte aligned for the vector path
  float* smem = reinterpret_cast<float*>(smem_v4);
  const int b = blockIdx.x, m = blockIdx.y;
  const int T = f.T, C = f.C, NH = f.NH, hd = C / NH;
  const SmemLayout L = smem_layout(T, C, NH);
  float* xs = smem + L.x;
  float* ln = smem + L.ln;
  float* qkv = smem + L.qkv;
  float* att = smem + L.att;
  float* fch = smem + L.fch;
  const float* P = params + static_cast<long long>(m) * f.per_member;
  const float* in = src + static_cast<long long>(b) * T * f.src_dim;

  // Embedding with bias, plus positions / sqrt(C). The source rows are staged in ln.
  for (int i = threadIdx.x; i < T * f.src_dim; i += blockDim.x) ln[i] = in[i];
  __syncthreads();
  block_linear<Shape::kRows>(xs, C, ln, f.src_dim, P + f.enc_w, P + f.enc_b, T, f.src_dim, C, false);
  __syncthreads();
  const float pos_scale = 1.f / sqrtf(float(C));
  for (int i = threadIdx.x; i < T * C; i += blockDim.x) xs[i] += pos_scale * __ldg(P + f.pos + i);
  __syncthreads();

  const float att_scale = 1.f / sqrtf(float(hd));
  for (int l = 0; l < f.n_layer; ++l) {
    block_layernorm(ln, xs, P + f.ln1[l], T, C);
    __syncthreads();
    block_linear<Shape::kRows>(qkv, L.ld_qkv, ln, C, P + f.qkv[l], nullptr, T, C, 3 * C, false);
    __syncthreads();
    // Scores: thread -> (head, query i, key j).
    for (int idx = threadIdx.x; idx < NH * T * T; idx += blockDim.x) {
      const int h = idx / (T * T), i = (idx / T) % T, j = idx % T;
      const float* q = qkv + i * L.ld_qkv + h * hd;
      const float* k = qkv + j * L.ld_qkv + C + h * hd;
      float s = 0.f;
      for (int d = 0; d < hd; ++d) s = __fmaf_rn(q[d], k[d], s);
      att[idx] = s * att_scale;
    }
    __syncthreads();
    // Softmax: warp -> one (head, query) row.
    for (int row = threadIdx.x / 32; row < NH * T; row += blockDim.x / 32) {
      float* a = att + row * T;
      const int lane = threadIdx.x % 32;
      float mx = -INFINITY;
      for (int j = lane; j < T; j += 32) mx = fmaxf(mx, a[j]);
      for (int o = 16; o > 0; o >>= 1) mx = fmaxf(mx, __shfl_xor_sync(0xffffffffu, mx, o));
      float s = 0.f;
      for (int j = lane; j < T; j += 32) { const float e = expf(a[j] - mx); a[j] = e; s += e; }
      for (int o = 16; o > 0; o >>= 1) s += __shfl_xor_sync(0xffffffffu, s, o);
      const float inv = 1.f / s;
      for (int j = lane; j < T; j += 32) a[j] *= inv;
    }
    __syncthreads();
    // y = att v: thread -> (query i, channel c); the result goes to ln (free until LN2).
    for (int idx = threadIdx.x; idx < T * C; idx += blockDim.x) {
      const int i = idx / C, c = idx % C, h = c / hd;
      const float* a = att + (h * T + i) * T;
      float s = 0.f;
      for (int j = 0; j < T; ++j) s = __fmaf_rn(a[j], qkv[j * L.ld_qkv + 2 * C + c], s);
      ln[idx] = s;
    }
    __syncthreads();
    block_linear<Shape::kRows>(xs, C, ln, C, P + f.proj[l], nullptr, T, C, C, true);
    __syncthreads();
    block_layernorm(ln, xs, P + f.ln2[l], T, C);
    __syncthreads();
    block_linear<Shape::kRows>(fch, 4 * C, ln, C, P + f.fc[l], nullptr, T, C, 4 * C, false);
    __syncthreads();
    for (int i = threadIdx.x; i < T * 4 * C; i += blockDim.x) {
      const float v = fch[i];
      fch[i] = 0.5f * v * (1.f + erff(v * 0.70710678118654752440f));
    }
    __syncthreads();
    block_linear<Shape::kRows>(xs, C, fch, 4 * C, P + f.mlp[l], nullptr, T, 4 * C, C, true);
    __syncthreads();
  }
  // Decoder (no final LayerNorm, as the reference) straight into out (B, T, members*K, out_dim).
  const int OUT = f.OUT, row_stride = members * OUT;
  float* o = out + static_cast<long long>(b) * T * row_stride + m * OUT;
  block_linear<Shape::kRows>(o, row_stride, xs, C, P + f.dec_w, P + f.dec_b, T, C, OUT, false);
  if (f.output_tanh) {
    __syncthreads();
    for (int i = threadIdx.x; i < T * OUT; i += blockDim.x) {
      float* d = o + (i / OUT) * row_stride + i % OUT;
      *d = tanhf(*d);
    }
  }
}

}  // namespace

namespace {
// The instantiated shapes; fused_block_shapes() lists the same.
template <class F>
void for_each_fused_shape(F&& f) {
  f(FusedShape<256, 8>{});
  f(FusedShape<512, 4>{});
  f(FusedShape<512, 8>{});
  f(FusedShape<1024, 2>{});
}
}  // namespace

std::vector<FusedBlockShape> fused_block_shapes() {
  std::vector<FusedBlockShape> v;
  for_each_fused_shape([&](auto shape) { v.push_back({decltype(shape)::kThreads, decltype(shape)::kRows}); });
  return v;
}

size_t fused_forward_smem_bytes(const nn::TransformerConfig& c) {
  return static_cast<size_t>(smem_layout(c.src_len, c.n_embd, c.n_head).total) * sizeof(float);
}

DeviceModel upload_model(const nn::Model& model) {
  const nn::TransformerConfig& c = model.config;
  nn::check_config(c);
  MISO_CHECK(!model.members.empty(), "CUDA forward: the model has no members");
  DeviceModel d;
  d.config = c;
  d.members = static_cast<int>(model.members.size());
  d.params_per_member = nn::param_count(c);
  MISO_CHECK(c.src_dim <= c.n_embd, "CUDA forward: src_dim must not exceed n_embd (source rows are staged in a (T, C) buffer)");
  d.offsets = make_offsets(c);
  d.smem_bytes = fused_forward_smem_bytes(c);
  int dev = 0, max_smem = 0;
  MISO_CUDA_CHECK(cudaGetDevice(&dev));
  MISO_CUDA_CHECK(cudaDeviceGetAttribute(&max_smem, cudaDevAttrMaxSharedMemoryPerBlockOptin, dev));
  MISO_CUDA_CHECK(cudaDeviceGetAttribute(&d.sm_count, cudaDevAttrMultiProcessorCount, dev));
  MISO_CHECK(d.smem_bytes <= static_cast<size_t>(max_smem), "CUDA forward: the fused kernel needs ", d.smem_bytes,
             " bytes of shared memory for this configuration, the device allows ", max_smem);
  for_each_fused_shape([&](auto shape) {
    MISO_CUDA_CHECK(cudaFuncSetAttribute(fused_forward_kernel<decltype(shape)>, cudaFuncAttributeMaxDynamicSharedMemorySize,
                                         static_cast<int>(d.smem_bytes)));
  });
  std::vector<float> host(static_cast<size_t>(d.members) * d.params_per_member);
  const auto specs = nn::param_layout(c);
  for (int m = 0; m < d.members; ++m) {
    const auto& w = model.members[m];
    MISO_CHECK(static_cast<long long>(w.size()) == d.params_per_member, "CUDA forward: member ", m, " has ", w.size(),
               " parameters, expected ", d.params_per_member);
    float* dst = host.data() + static_cast<size_t>(m) * d.params_per_member;
    for (const auto& s : specs) {
      const bool is_linear = s.shape.size() == 2 && s.name.find("time_emb") == std::string::npos;
      if (!is_linear) {
        std::copy(w.begin() + s.offset, w.begin() + s.offset + s.size, dst + s.offset);
        continue;
      }
      const long long OC = s.shape[0], IC = s.shape[1];  // torch Linear (OC, IC) -> (IC, OC)
      for (long long o = 0; o < OC; ++o)
        for (long long i = 0; i < IC; ++i) dst[s.offset + i * OC + o] = w[s.offset + o * IC + i];
    }
  }
  d.params.resize(host.size());
  d.params.upload(host.data(), host.size());
  d.layered = std::make_shared<DeviceModel::Layered>();
  d.layered->params.resize(host.size());
  for (int m = 0; m < d.members; ++m)
    MISO_CUDA_CHECK(cudaMemcpy(d.layered->params.data() + static_cast<size_t>(m) * d.params_per_member, model.members[m].data(),
                               sizeof(float) * d.params_per_member, cudaMemcpyHostToDevice));
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
  return d;
}

const char* forward_impl_name(ForwardImpl impl) {
  switch (impl) {
    case ForwardImpl::fused_block_per_problem: return "fused_block_per_problem";
    case ForwardImpl::layered_cublas: return "layered_cublas";
  }
  return "?";
}

namespace {
void layered_forward(const DeviceModel& m, const float* src, int B, float* out, cudaStream_t stream) {
  DeviceModel::Layered& L = *m.layered;
  // Made at the first layered call: a cuBLAS handle and an activation arena that fused-only users
  // never need.
  if (!L.net) L.net = std::make_shared<train::DeviceTransformer<float>>(m.config, stream);
  L.net->set_stream(stream);
  const int T = m.config.src_len, row = m.config.K * m.config.out_dim;
  for (int k = 0; k < m.members; ++k) {
    const float* params = L.params.data() + static_cast<size_t>(k) * m.params_per_member;
    if (m.members == 1) {
      L.net->forward(params, src, B, out, nullptr);
      break;
    }
    // An ensemble's member k fills candidate slots [k K, (k+1) K) of every (b, t) row.
    L.member_out.reserve(static_cast<size_t>(B) * T * row);
    L.net->forward(params, src, B, L.member_out.data(), nullptr);
    MISO_CUDA_CHECK(cudaMemcpy2DAsync(out + static_cast<size_t>(k) * row, sizeof(float) * m.members * row, L.member_out.data(),
                                      sizeof(float) * row, sizeof(float) * row, static_cast<size_t>(B) * T,
                                      cudaMemcpyDeviceToDevice, stream));
  }
}
}  // namespace

void model_forward(const DeviceModel& m, const float* src, int B, float* out, cudaStream_t stream, ForwardImpl impl) {
  MISO_CHECK(B >= 1 && src && out, "CUDA forward: need B >= 1 and device pointers");
  if (impl == ForwardImpl::layered_cublas) {
    MISO_CHECK(m.layered != nullptr, "CUDA forward: this DeviceModel was not made by upload_model");
    layered_forward(m, src, B, out, stream);
    return;
  }
  MISO_CHECK(impl == ForwardImpl::fused_block_per_problem, "CUDA forward: unknown implementation");
  const dim3 grid(static_cast<unsigned>(B), static_cast<unsigned>(m.members));
  FusedBlockShape want = m.fused_shape;
  if (want.threads == 0) want = B <= m.sm_count ? FusedBlockShape{512, 8} : FusedBlockShape{256, 8};
  bool launched = false;
  for_each_fused_shape([&](auto shape) {
    using Shape = decltype(shape);
    if (launched || want.threads != Shape::kThreads || want.rows != Shape::kRows) return;
    fused_forward_kernel<Shape><<<grid, Shape::kThreads, m.smem_bytes, stream>>>(m.offsets, m.params.data(), src, out, m.members);
    MISO_CUDA_CHECK_LAUNCH("fused_forward_kernel");
    launched = true;
  });
  MISO_CHECK(launched, "CUDA forward: no fused kernel for ", want.threads, " threads x ", want.rows,
             " rows (see fused_block_shapes())");
}

}  // namespace miso::cuda
