// The Transformer's forward and backward on whole (B*T, C) blocks; see transformer.hpp.
#include "host/nn/transformer.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include "kernels/common/philox.hpp"
#include "miso/error.hpp"
#include "miso/parallel.hpp"
#include "miso/task_registry.hpp"

namespace miso::nn {

TransformerConfig default_config(const std::string& task, int K) {
  TransformerConfig c;
  const TaskShape s = task_shape(task);
  c.src_dim = s.nx + s.nu;
  c.src_len = s.horizon;
  c.out_dim = s.nu;
  c.K = K;
  if (find_task(task).traits.toy_network) {  // §10: 1 layer, 1 head, width 1, no dropout, tanh outputs
    c.n_layer = 1;
    c.n_head = 1;
    c.n_embd = 1;
    c.dropout = 0;
    c.src_dim = 1;
    c.output_tanh = true;
  }
  return c;
}

void check_config(const TransformerConfig& c) {
  MISO_CHECK(c.n_layer >= 0 && c.n_head > 0 && c.n_embd > 0 && c.src_dim > 0 && c.src_len > 0 && c.out_dim > 0 && c.K > 0,
             "transformer config: sizes must be positive (n_layer ", c.n_layer, ", n_head ", c.n_head, ", n_embd ", c.n_embd,
             ", src_dim ", c.src_dim, ", src_len ", c.src_len, ", out_dim ", c.out_dim, ", K ", c.K, ")");
  MISO_CHECK(c.n_embd % c.n_head == 0, "transformer config: n_embd ", c.n_embd, " is not divisible by n_head ", c.n_head);
  MISO_CHECK(c.dropout >= 0 && c.dropout < 1, "transformer config: dropout ", c.dropout, " not in [0, 1)");
}

std::vector<ParamSpec> param_layout(const TransformerConfig& c) {
  const TransformerParamLayout p = transformer_param_layout(c);
  std::vector<ParamSpec> v;
  // Names and shapes here, offsets from the layout: each tensor must start where the one before ends.
  auto add = [&](std::string name, int64_t offset, std::vector<int64_t> shape, bool trainable = true) {
    int64_t n = 1;
    for (auto d : shape) n *= d;
    const int64_t expected = v.empty() ? 0 : v.back().offset + v.back().size;
    MISO_CHECK(offset == expected, "param_layout: ", name, " at ", offset, ", transformer_param_layout has ", expected);
    v.push_back({std::move(name), std::move(shape), offset, n, trainable});
  };
  const int64_t C = c.n_embd, OUT = static_cast<int64_t>(c.K) * c.out_dim;
  add("transformer.src_enc.weight", p.enc_w, {C, c.src_dim});
  add("transformer.src_enc.bias", p.enc_b, {C});
  add("transformer.time_emb.emb.weight", p.pos, {c.src_len, C});
  for (int l = 0; l < c.n_layer; ++l) {
    const std::string name = "transformer.h." + std::to_string(l) + ".";
    const int64_t at = p.layer(l);
    add(name + "ln_1.weight", at + p.ln1, {C});
    add(name + "attn.c_attn.weight", at + p.qkv, {3 * C, C});
    add(name + "attn.c_proj.weight", at + p.proj, {C, C});
    add(name + "ln_2.weight", at + p.ln2, {C});
    add(name + "mlp.c_fc.weight", at + p.fc, {4 * C, C});
    add(name + "mlp.c_proj.weight", at + p.mlp, {C, 4 * C});
  }
  add("transformer.ln_f.weight", p.lnf, {C}, false);
  add("dec.weight", p.dec_w, {OUT, C});
  add("dec.bias", p.dec_b, {OUT});
  MISO_CHECK(v.back().offset + v.back().size == p.count, "param_layout: ", v.back().offset + v.back().size,
             " parameters, transformer_param_layout has ", p.count);
  return v;
}

int64_t param_count(const TransformerConfig& c) { return transformer_param_layout(c).count; }

template <class P>
TransformerTensors<P> carve_tensors(const TransformerConfig& c, P base) {
  const TransformerParamLayout p = transformer_param_layout(c);
  TransformerTensors<P> t;
  t.enc_w = base + p.enc_w;
  t.enc_b = base + p.enc_b;
  t.pos = base + p.pos;
  t.layers.resize(c.n_layer);
  for (int l = 0; l < c.n_layer; ++l) {
    auto& L = t.layers[l];
    const P at = base + p.layer(l);
    L.ln1_w = at + p.ln1;
    L.qkv_w = at + p.qkv;
    L.proj_w = at + p.proj;
    L.ln2_w = at + p.ln2;
    L.fc_w = at + p.fc;
    L.mlp_w = at + p.mlp;
  }
  t.lnf_w = base + p.lnf;
  t.dec_w = base + p.dec_w;
  t.dec_b = base + p.dec_b;
  return t;
}

template <class S>
void init_params(const TransformerConfig& c, S* params, uint64_t seed) {
  check_config(c);
  const auto specs = param_layout(c);
  for (size_t i = 0; i < specs.size(); ++i) {
    const ParamSpec& p = specs[i];
    S* w = params + p.offset;
    const bool is_bias = p.name.size() > 5 && p.name.compare(p.name.size() - 5, 5, ".bias") == 0;
    const bool is_ln = p.name.find("ln_") != std::string::npos;
    const bool is_pos = p.name.find("time_emb") != std::string::npos;
    double std_dev = 0;
    if (is_pos) std_dev = 0.02;
    else if (!is_bias && !is_ln) std_dev = std::sqrt(2.0 / static_cast<double>(p.shape[0] + p.shape[1]));  // Xavier normal
    for (int64_t j = 0; j < p.size; ++j) {
      if (is_ln) w[j] = S(1);
      else if (is_bias) w[j] = S(0);
      else w[j] = S(std_dev * philox_normal(seed, 0x1A17u, static_cast<uint32_t>(i), 0, static_cast<uint32_t>(j)));
    }
  }
}

namespace {
template <class S>
void ensure(std::vector<S>& v, size_t n) {
  if (v.size() != n) v.assign(n, S(0));
}
enum Site : uint32_t { kAttProb = 0, kAttResid = 1, kMlpResid = 2 };
}  // namespace

template <class S>
PackedLinears<S> pack_linears(const TransformerConfig& c, const S* params) {
  check_config(c);
  const auto W = carve_tensors<const S*>(c, params);
  const int C = c.n_embd, OUT = c.K * c.out_dim;
  PackedLinears<S> p;
  p.source = params;
  p.source_count = param_count(c);
  int64_t size = 0;
  auto place = [&](int OC, int IC) {
    const int64_t at = size;
    size += static_cast<int64_t>(IC) * linear_packed_stride<S>(OC);
    return at;
  };
  p.enc = place(C, c.src_dim);
  p.layers.resize(c.n_layer);
  for (auto& L : p.layers) {
    L.qkv = place(3 * C, C);
    L.proj = place(C, C);
    L.fc = place(4 * C, C);
    L.mlp = place(C, 4 * C);
  }
  p.dec = place(OUT, C);
  p.data.resize(static_cast<size_t>(size));
  S* d = p.data.data();
  linear_pack_weight(d + p.enc, W.enc_w, C, c.src_dim);
  for (int l = 0; l < c.n_layer; ++l) {
    const auto& L = W.layers[l];
    const auto& P = p.layers[l];
    linear_pack_weight(d + P.qkv, L.qkv_w, 3 * C, C);
    linear_pack_weight(d + P.proj, L.proj_w, C, C);
    linear_pack_weight(d + P.fc, L.fc_w, 4 * C, C);
    linear_pack_weight(d + P.mlp, L.mlp_w, C, 4 * C);
  }
  linear_pack_weight(d + p.dec, W.dec_w, OUT, C);
  return p;
}

namespace {
// Bands of token rows for an eval-mode forward: each band runs every layer on its own rows, and the
// bands meet only where attention reads every token's keys and values (once per layer). One pool
// loop per layer instead of one per product; every row still gets the same operations, so the
// outputs are those of one band. Small forwards gain the most: at B = 1 the products' own split lost
// on 2 threads, the bands run 1.3-1.7x faster (bench/results/2026-12-18_cpu_forward_bands.md).
// Only as many bands as the pool would run at once now: bands run one after the other cost more
// than one band (a B = 1 driving forward in 2 bands on one thread: 378 vs 345 µs).
int forward_bands(int64_t rows, double flops_per_layer) {
  if (rows < 16 || flops_per_layer < 1e6) return 1;
  return miso::parallel_threads_for(std::min<int64_t>(miso::parallel_threads(), rows / 8));
}
// [begin, end) of band i of n over `rows` rows, in multiples of 4 rows (the products' row tile).
void band(int64_t rows, int i, int n, int64_t* begin, int64_t* end) {
  const int64_t quads = (rows + 3) / 4;
  *begin = std::min(rows, quads * i / n * 4);
  *end = std::min(rows, quads * (i + 1) / n * 4);
}
}  // namespace

template <class S>
void transformer_forward(const TransformerConfig& c, const S* params, const S* src, int B, S* out, TransformerContext<S>& ctx,
                         const DropoutRng* dropout, const PackedLinears<S>* packed) {
  check_config(c);
  MISO_CHECK(B >= 0, "transformer_forward: negative batch");
  MISO_CHECK(!packed || (packed->source == params && packed->source_count == param_count(c) &&
                         static_cast<int>(packed->layers.size()) == c.n_layer),
             "transformer_forward: the packed weights were made from other parameters or another configuration");
  const auto W = carve_tensors<const S*>(c, params);
  const int T = c.src_len, C = c.n_embd, NH = c.n_head, N = B * T, OUT = c.K * c.out_dim;
  const size_t NC = static_cast<size_t>(N) * C;
  const bool train = dropout != nullptr && c.dropout > 0;
  // Bands need the weights packed once (each band's products would repack them all; packing them
  // here per call cost more than the bands gained: 530 vs 410 µs at B = 1 on 2 threads).
  const int bands = train || !packed ? 1 : forward_bands(N, 24.0 * N * C * C);
  ctx.B = B;
  ctx.training = train;
  ctx.src.assign(src, src + static_cast<size_t>(N) * c.src_dim);
  ensure(ctx.x0, NC);
  ctx.layers.resize(c.n_layer);
  for (int l = 0; l < c.n_layer; ++l) {
    auto& A = ctx.layers[l];
    ensure(A.ln1, NC); ensure(A.ln1_mean, N); ensure(A.ln1_rstd, N); ensure(A.qkv, 3 * NC);
    ensure(A.att, static_cast<size_t>(B) * NH * T * T); ensure(A.atty, NC); ensure(A.res1, NC);
    ensure(A.ln2, NC); ensure(A.ln2_mean, N); ensure(A.ln2_rstd, N); ensure(A.fch, 4 * NC); ensure(A.fch_gelu, 4 * NC);
    ensure(A.res2, NC);
    if (train) {
      const uint32_t site = 3u * static_cast<uint32_t>(l);
      ensure(A.att_mask, A.att.size()); ensure(A.proj_mask, NC); ensure(A.mlp_mask, NC);
      const int64_t r0 = dropout->first_row, att_row = static_cast<int64_t>(NH) * T * T, row = static_cast<int64_t>(T) * C;
      dropout_mask(A.att_mask.data(), static_cast<int64_t>(A.att_mask.size()), c.dropout, dropout->seed, dropout->step, site + kAttProb, r0 * att_row);
      dropout_mask(A.proj_mask.data(), static_cast<int64_t>(NC), c.dropout, dropout->seed, dropout->step, site + kAttResid, r0 * row);
      dropout_mask(A.mlp_mask.data(), static_cast<int64_t>(NC), c.dropout, dropout->seed, dropout->step, site + kMlpResid, r0 * row);
    } else {
      A.att_mask.clear(); A.proj_mask.clear(); A.mlp_mask.clear();
    }
  }
  ensure(ctx.out, static_cast<size_t>(N) * OUT);

  // A Linear on rows [r0, r1) through its packed weight when there is one (packed_at: its offset in packed->data).
  auto linear = [packed](S* y, const S* x, const S* w, int64_t packed_at, const S* bias, int64_t r0, int64_t r1, int IC, int OC) {
    const int n = static_cast<int>(r1 - r0);
    if (packed) linear_forward_packed(y + r0 * OC, x + r0 * IC, packed->data.data() + packed_at, bias, n, IC, OC);
    else linear_forward(y + r0 * OC, x + r0 * IC, w, bias, n, IC, OC);
  };
  auto offsets = [packed](int l) { return packed ? packed->layers[l] : typename PackedLinears<S>::Layer{}; };
  auto layer_input = [&](int l) -> const S* { return l == 0 ? ctx.x0.data() : ctx.layers[l - 1].res2.data(); };
  // What follows a layer's input on rows [r0, r1): LN1 and q, k, v of layer l, or (l = n_layer) the
  // decoder with bias (no final LayerNorm: ln_f is unused in the reference).
  auto open_layer = [&](int l, int64_t r0, int64_t r1) {
    const S* x = layer_input(l);
    if (l == c.n_layer) {
      linear(ctx.out.data(), x, W.dec_w, packed ? packed->dec : 0, W.dec_b, r0, r1, C, OUT);
      if (c.output_tanh)
        for (int64_t i = r0 * OUT; i < r1 * OUT; ++i) ctx.out[i] = std::tanh(ctx.out[i]);
      return;
    }
    auto& A = ctx.layers[l];
    layernorm_forward(A.ln1.data() + r0 * C, A.ln1_mean.data() + r0, A.ln1_rstd.data() + r0, x + r0 * C, W.layers[l].ln1_w,
                      static_cast<int>(r1 - r0), C);
    linear(A.qkv.data(), A.ln1.data(), W.layers[l].qkv_w, offsets(l).qkv, nullptr, r0, r1, C, 3 * C);
  };
  // Embedding with bias, plus learned positions scaled by n_embd^-1/2; then layer 0's start.
  auto embed = [&](int64_t r0, int64_t r1) {
    linear(ctx.x0.data(), src, W.enc_w, packed ? packed->enc : 0, W.enc_b, r0, r1, c.src_dim, C);
    const S pos_scale = S(1) / std::sqrt(S(C));
    for (int64_t r = r0; r < r1; ++r)
      for (int ch = 0; ch < C; ++ch) ctx.x0[static_cast<size_t>(r) * C + ch] += pos_scale * W.pos[(r % T) * C + ch];
    open_layer(0, r0, r1);
  };
  // The rest of layer l on rows [r0, r1), then the next one's start:
  // h = h + drop(proj(attn(LN1(h)))), h = h + drop(mlp(LN2(h))).
  auto finish_layer = [&](int l, int64_t r0, int64_t r1) {
    auto& A = ctx.layers[l];
    const auto& L = W.layers[l];
    const auto at = offsets(l);
    const S* x = layer_input(l);
    const int n = static_cast<int>(r1 - r0);
    const size_t a = static_cast<size_t>(r0) * C, e = static_cast<size_t>(r1) * C;
    if (bands == 1)  // all rows, the heads shared out
      attention_forward(A.atty.data(), A.att.data(), A.qkv.data(), train ? A.att_mask.data() : nullptr, B, T, C, NH);
    else
      attention_forward_rows(A.atty.data(), A.att.data(), A.qkv.data(), B, T, C, NH, r0, r1);
    linear(A.res1.data(), A.atty.data(), L.proj_w, at.proj, nullptr, r0, r1, C, C);
    if (train) dropout_forward(A.res1.data(), A.res1.data(), A.proj_mask.data(), static_cast<int64_t>(NC));
    for (size_t i = a; i < e; ++i) A.res1[i] += x[i];
    layernorm_forward(A.ln2.data() + r0 * C, A.ln2_mean.data() + r0, A.ln2_rstd.data() + r0, A.res1.data() + a, L.ln2_w, n, C);
    linear(A.fch.data(), A.ln2.data(), L.fc_w, at.fc, nullptr, r0, r1, C, 4 * C);
    gelu_forward(A.fch_gelu.data() + 4 * a, A.fch.data() + 4 * a, static_cast<int64_t>(4 * (e - a)));
    linear(A.res2.data(), A.fch_gelu.data(), L.mlp_w, at.mlp, nullptr, r0, r1, 4 * C, C);
    if (train) dropout_forward(A.res2.data(), A.res2.data(), A.mlp_mask.data(), static_cast<int64_t>(NC));
    for (size_t i = a; i < e; ++i) A.res2[i] += A.res1[i];
    open_layer(l + 1, r0, r1);
  };
  auto on_bands = [&](const std::function<void(int64_t, int64_t)>& step) {
    if (bands == 1) return step(0, N);  // the products share themselves out
    miso::parallel_chunks(bands, [&](int64_t i) {
      int64_t r0, r1;
      band(N, static_cast<int>(i), bands, &r0, &r1);
      step(r0, r1);
    });
  };
  on_bands(embed);
  for (int l = 0; l < c.n_layer; ++l) on_bands([&](int64_t r0, int64_t r1) { finish_layer(l, r0, r1); });
  std::copy(ctx.out.begin(), ctx.out.end(), out);
}

template <class S>
void transformer_backward(const TransformerConfig& c, const S* params, TransformerContext<S>& ctx, const S* dout, S* grads,
                          GradientMode mode, S* dsrc) {
  const auto W = carve_tensors<const S*>(c, params);
  const auto G = carve_tensors<S*>(c, grads);
  const int B = ctx.B, T = c.src_len, C = c.n_embd, NH = c.n_head, N = B * T, OUT = c.K * c.out_dim;
  const size_t NC = static_cast<size_t>(N) * C;
  MISO_CHECK(ctx.layers.size() == static_cast<size_t>(c.n_layer) && ctx.out.size() == static_cast<size_t>(N) * OUT,
             "transformer_backward: context does not hold a forward pass of this configuration");
  const bool train = ctx.training;
  // Scratch: dx (NC) | dout_pre (N*OUT) | dA (NC) | dB (4NC) | dC (4NC) | dqkv (3NC)
  ensure(ctx.scratch, NC + static_cast<size_t>(N) * OUT + NC + 8 * NC + 3 * NC);
  S* dx = ctx.scratch.data();
  S* dpre = dx + NC;
  S* dA = dpre + static_cast<size_t>(N) * OUT;
  S* dB = dA + NC;
  S* dC = dB + 4 * NC;
  S* dqkv = dC + 4 * NC;
  std::fill(dx, dx + NC, S(0));

  for (size_t i = 0; i < static_cast<size_t>(N) * OUT; ++i)
    dpre[i] = c.output_tanh ? dout[i] * (S(1) - ctx.out[i] * ctx.out[i]) : dout[i];
  const S* x_last = c.n_layer > 0 ? ctx.layers.back().res2.data() : ctx.x0.data();
  linear_backward(dx, G.dec_w, G.dec_b, dpre, x_last, W.dec_w, N, C, OUT, mode);

  for (int l = c.n_layer - 1; l >= 0; --l) {
    auto& A = ctx.layers[l];
    const auto& L = W.layers[l];
    const auto& GL = G.layers[l];
    const S* x_in = l > 0 ? ctx.layers[l - 1].res2.data() : ctx.x0.data();
    // res2 = res1 + drop(mlp): the residual passes dx through; the branch gets dx * mask.
    if (train) for (size_t i = 0; i < NC; ++i) dA[i] = dx[i] * A.mlp_mask[i];
    else std::copy(dx, dx + NC, dA);
    std::fill(dB, dB + 4 * NC, S(0));
    linear_backward(dB, GL.mlp_w, static_cast<S*>(nullptr), dA, A.fch_gelu.data(), L.mlp_w, N, 4 * C, C, mode);
    std::fill(dC, dC + 4 * NC, S(0));
    gelu_backward(dC, A.fch.data(), dB, static_cast<int64_t>(4 * NC));
    std::fill(dA, dA + NC, S(0));
    linear_backward(dA, GL.fc_w, static_cast<S*>(nullptr), dC, A.ln2.data(), L.fc_w, N, C, 4 * C, mode);
    layernorm_backward(dx, GL.ln2_w, dA, A.res1.data(), L.ln2_w, A.ln2_mean.data(), A.ln2_rstd.data(), N, C, mode);
    // res1 = x_in + drop(proj(attn))
    if (train) for (size_t i = 0; i < NC; ++i) dA[i] = dx[i] * A.proj_mask[i];
    else std::copy(dx, dx + NC, dA);
    std::fill(dB, dB + NC, S(0));
    linear_backward(dB, GL.proj_w, static_cast<S*>(nullptr), dA, A.atty.data(), L.proj_w, N, C, C, mode);
    std::fill(dqkv, dqkv + 3 * NC, S(0));
    attention_backward(dqkv, dB, A.qkv.data(), A.att.data(), train ? A.att_mask.data() : static_cast<const S*>(nullptr), B, T, C, NH);
    std::fill(dA, dA + NC, S(0));
    linear_backward(dA, GL.qkv_w, static_cast<S*>(nullptr), dqkv, A.ln1.data(), L.qkv_w, N, C, 3 * C, mode);
    layernorm_backward(dx, GL.ln1_w, dA, x_in, L.ln1_w, A.ln1_mean.data(), A.ln1_rstd.data(), N, C, mode);
  }
  // Positions and embedding.
  if (mode != GradientMode::Ignore) {
    const S pos_scale = S(1) / std::sqrt(S(C));
    std::vector<S> gp(static_cast<size_t>(T) * C, S(0));
    for (int b = 0; b < B; ++b)
      for (size_t i = 0; i < static_cast<size_t>(T) * C; ++i) gp[i] += dx[static_cast<size_t>(b) * T * C + i];
    for (size_t i = 0; i < gp.size(); ++i) {
      if (mode == GradientMode::Overwrite) G.pos[i] = pos_scale * gp[i];
      else G.pos[i] += pos_scale * gp[i];
    }
    if (mode == GradientMode::Overwrite) std::fill(G.lnf_w, G.lnf_w + C, S(0));
  }
  linear_backward(dsrc, G.enc_w, G.enc_b, dx, ctx.src.data(), W.enc_w, N, c.src_dim, C, mode);
}

template TransformerTensors<float*> carve_tensors<float*>(const TransformerConfig&, float*);
template TransformerTensors<const float*> carve_tensors<const float*>(const TransformerConfig&, const float*);
template TransformerTensors<double*> carve_tensors<double*>(const TransformerConfig&, double*);
template TransformerTensors<const double*> carve_tensors<const double*>(const TransformerConfig&, const double*);
template void init_params<float>(const TransformerConfig&, float*, uint64_t);
template void init_params<double>(const TransformerConfig&, double*, uint64_t);
template PackedLinears<float> pack_linears<float>(const TransformerConfig&, const float*);
template PackedLinears<double> pack_linears<double>(const TransformerConfig&, const double*);
template void transformer_forward<float>(const TransformerConfig&, const float*, const float*, int, float*, TransformerContext<float>&,
                                         const DropoutRng*, const PackedLinears<float>*);
template void transformer_forward<double>(const TransformerConfig&, const double*, const double*, int, double*,
                                          TransformerContext<double>&, const DropoutRng*, const PackedLinears<double>*);
template void transformer_backward<float>(const TransformerConfig&, const float*, TransformerContext<float>&, const float*, float*,
                                          GradientMode, float*);
template void transformer_backward<double>(const TransformerConfig&, const double*, TransformerContext<double>&, const double*,
                                           double*, GradientMode, double*);

}  // namespace miso::nn
