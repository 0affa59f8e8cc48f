// The Transformer on the GPU from the layer kernels; see transformer_train.h. The sequence of calls is
// host/nn/transformer.cpp's, line for line, so a difference to the CPU is a layer's, not the order's.
#include "cuda/nn/transformer_train.h"

#include <cmath>

#include "cuda/common/check.h"
#include "miso/error.hpp"

namespace miso::cuda::train {

namespace {
enum Site : uint32_t { kAttProb = 0, kAttResid = 1, kMlpResid = 2 };  // as host/nn/transformer.cpp
constexpr size_t kAlign = 64;  // elements: every carved array starts 256-byte aligned (float)
size_t aligned(size_t n) { return (n + kAlign - 1) / kAlign * kAlign; }
}  // namespace

template <class S>
DeviceTransformer<S>::DeviceTransformer(const nn::TransformerConfig& config, cudaStream_t stream)
    : c_(config), stream_(stream), blas_(stream) {
  nn::check_config(c_);
}

template <class S>
void DeviceTransformer<S>::reserve(int B) {
  if (B <= capacity_) return;
  const int T = c_.src_len, C = c_.n_embd, NH = c_.n_head;
  const size_t N = static_cast<size_t>(B) * T, NC = N * C, OUT = static_cast<size_t>(c_.K) * c_.out_dim;
  const size_t att = static_cast<size_t>(B) * NH * T * T;
  // Sizes in carve order: inputs/outputs, per layer, then backward scratch.
  std::vector<size_t> sizes = {N * c_.src_dim, NC, N * OUT};
  for (int l = 0; l < c_.n_layer; ++l)
    for (size_t s : {NC, N, N, 3 * NC, att, att, NC, NC, NC, NC, N, N, 4 * NC, 4 * NC, NC, NC}) sizes.push_back(s);
  for (size_t s : {NC, N * OUT, NC, 4 * NC, 4 * NC, 3 * NC, static_cast<size_t>(layernorm_backward_work(static_cast<int>(N), C))})
    sizes.push_back(s);
  size_t total = 0;
  for (size_t s : sizes) total += aligned(s);
  arena_.resize(total);
  S* p = arena_.data();
  size_t i = 0;
  auto next = [&]() { S* q = p; p += aligned(sizes[i++]); return q; };
  src_ = next(); x0_ = next(); out_ = next();
  layers_.assign(c_.n_layer, Layer{});
  for (Layer& L : layers_) {
    L.ln1 = next(); L.ln1_mean = next(); L.ln1_rstd = next(); L.qkv = next(); L.att = next(); L.att_mask = next();
    L.atty = next(); L.proj_mask = next(); L.res1 = next(); L.ln2 = next(); L.ln2_mean = next(); L.ln2_rstd = next();
    L.fch = next(); L.fch_gelu = next(); L.mlp_mask = next(); L.res2 = next();
  }
  dx_ = next(); dpre_ = next(); dA_ = next(); dB_ = next(); dC_ = next(); dqkv_ = next(); ln_work_ = next();
  capacity_ = B;
}

template <class S>
void DeviceTransformer<S>::forward(const S* params, const S* src, int B, S* out, const nn::DropoutRng* dropout) {
  MISO_CHECK(B >= 1, "DeviceTransformer::forward: batch ", B, " < 1");
  MISO_CHECK(params && src && out, "DeviceTransformer::forward: null device pointer");
  reserve(B);
  const auto W = nn::carve_tensors<const S*>(c_, params);
  const int T = c_.src_len, C = c_.n_embd, NH = c_.n_head, N = B * T, OUT = c_.K * c_.out_dim;
  const int64_t NC = static_cast<int64_t>(N) * C;
  const bool train = dropout != nullptr && c_.dropout > 0;
  B_ = B;
  training_ = train;
  MISO_CUDA_CHECK(cudaMemcpyAsync(src_, src, sizeof(S) * N * c_.src_dim, cudaMemcpyDeviceToDevice, stream_));

  linear_forward(blas_, x0_, src_, W.enc_w, W.enc_b, N, c_.src_dim, C);
  add_positions(x0_, W.pos, S(1) / std::sqrt(S(C)), B, T, C, stream_);

  const S* x = x0_;
  for (int l = 0; l < c_.n_layer; ++l) {
    Layer& A = layers_[l];
    const auto& L = W.layers[l];
    if (train) {
      const uint32_t site = 3u * static_cast<uint32_t>(l);
      const int64_t r0 = dropout->first_row, att_row = static_cast<int64_t>(NH) * T * T, row = static_cast<int64_t>(T) * C;
      const int64_t n_att = static_cast<int64_t>(B) * att_row;
      dropout_mask(A.att_mask, n_att, c_.dropout, dropout->seed, dropout->step, site + kAttProb, r0 * att_row, stream_);
      dropout_mask(A.proj_mask, NC, c_.dropout, dropout->seed, dropout->step, site + kAttResid, r0 * row, stream_);
      dropout_mask(A.mlp_mask, NC, c_.dropout, dropout->seed, dropout->step, site + kMlpResid, r0 * row, stream_);
    }
    // h = h + drop(proj(attn(LN1(h))))
    layernorm_forward(A.ln1, A.ln1_mean, A.ln1_rstd, x, L.ln1_w, N, C, stream_);
    linear_forward(blas_, A.qkv, A.ln1, L.qkv_w, static_cast<const S*>(nullptr), N, C, 3 * C);
    attention_forward(A.atty, A.att, A.qkv, train ? A.att_mask : static_cast<const S*>(nullptr), B, T, C, NH, stream_);
    linear_forward(blas_, A.res1, A.atty, L.proj_w, static_cast<const S*>(nullptr), N, C, C);
    if (train) multiply(A.res1, A.res1, A.proj_mask, NC, stream_);
    add_inplace(A.res1, x, NC, stream_);
    // h = h + drop(mlp(LN2(h)))
    layernorm_forward(A.ln2, A.ln2_mean, A.ln2_rstd, A.res1, L.ln2_w, N, C, stream_);
    linear_forward(blas_, A.fch, A.ln2, L.fc_w, static_cast<const S*>(nullptr), N, C, 4 * C);
    gelu_forward(A.fch_gelu, A.fch, 4 * NC, stream_);
    linear_forward(blas_, A.res2, A.fch_gelu, L.mlp_w, static_cast<const S*>(nullptr), N, 4 * C, C);
    if (train) multiply(A.res2, A.res2, A.mlp_mask, NC, stream_);
    add_inplace(A.res2, A.res1, NC, stream_);
    x = A.res2;
  }
  linear_forward(blas_, out_, x, W.dec_w, W.dec_b, N, C, OUT);
  if (c_.output_tanh) tanh_forward(out_, static_cast<int64_t>(N) * OUT, stream_);
  MISO_CUDA_CHECK(cudaMemcpyAsync(out, out_, sizeof(S) * N * OUT, cudaMemcpyDeviceToDevice, stream_));
}

template <class S>
void DeviceTransformer<S>::backward(const S* params, const S* dout, S* grads, nn::GradientMode mode, S* dsrc) {
  MISO_CHECK(B_ >= 1, "DeviceTransformer::backward: no forward pass to differentiate");
  MISO_CHECK(params && dout && grads, "DeviceTransformer::backward: null device pointer");
  using nn::GradientMode;
  const auto W = nn::carve_tensors<const S*>(c_, params);
  const auto G = nn::carve_tensors<S*>(c_, grads);
  const int B = B_, T = c_.src_len, C = c_.n_embd, NH = c_.n_head, N = B * T, OUT = c_.K * c_.out_dim;
  const int64_t NC = static_cast<int64_t>(N) * C, NO = static_cast<int64_t>(N) * OUT;
  const bool train = training_;
  MISO_CUDA_CHECK(cudaMemsetAsync(dx_, 0, sizeof(S) * NC, stream_));
  if (c_.output_tanh) tanh_backward(dpre_, dout, out_, NO, stream_);
  else MISO_CUDA_CHECK(cudaMemcpyAsync(dpre_, dout, sizeof(S) * NO, cudaMemcpyDeviceToDevice, stream_));
  const S* x_last = c_.n_layer > 0 ? layers_.back().res2 : x0_;
  linear_backward(blas_, dx_, G.dec_w, G.dec_b, dpre_, x_last, W.dec_w, N, C, OUT, mode);

  auto zero = [&](S* p, int64_t n) { MISO_CUDA_CHECK(cudaMemsetAsync(p, 0, sizeof(S) * n, stream_)); };
  auto branch = [&](const S* mask) {  // dA = dx * mask (train) or dx
    if (train) multiply(dA_, dx_, mask, NC, stream_);
    else MISO_CUDA_CHECK(cudaMemcpyAsync(dA_, dx_, sizeof(S) * NC, cudaMemcpyDeviceToDevice, stream_));
  };
  for (int l = c_.n_layer - 1; l >= 0; --l) {
    Layer& A = layers_[l];
    const auto& L = W.layers[l];
    const auto& GL = G.layers[l];
    const S* x_in = l > 0 ? layers_[l - 1].res2 : x0_;
    // res2 = res1 + drop(mlp(LN2(res1)))
    branch(A.mlp_mask);
    zero(dB_, 4 * NC);
    linear_backward(blas_, dB_, GL.mlp_w, static_cast<S*>(nullptr), dA_, A.fch_gelu, L.mlp_w, N, 4 * C, C, mode);
    zero(dC_, 4 * NC);
    gelu_backward(dC_, A.fch, dB_, 4 * NC, stream_);
    zero(dA_, NC);
    linear_backward(blas_, dA_, GL.fc_w, static_cast<S*>(nullptr), dC_, A.ln2, L.fc_w, N, C, 4 * C, mode);
    layernorm_backward(dx_, GL.ln2_w, dA_, A.res1, L.ln2_w, A.ln2_mean, A.ln2_rstd, N, C, mode, stream_, ln_work_);
    // res1 = x_in + drop(proj(attn(LN1(x_in))))
    branch(A.proj_mask);
    zero(dB_, NC);
    linear_backward(blas_, dB_, GL.proj_w, static_cast<S*>(nullptr), dA_, A.atty, L.proj_w, N, C, C, mode);
    zero(dqkv_, 3 * NC);
    attention_backward(dqkv_, dB_, A.qkv, A.att, train ? A.att_mask : static_cast<const S*>(nullptr), B, T, C, NH, stream_);
    zero(dA_, NC);
    linear_backward(blas_, dA_, GL.qkv_w, static_cast<S*>(nullptr), dqkv_, A.ln1, L.qkv_w, N, C, 3 * C, mode);
    layernorm_backward(dx_, GL.ln1_w, dA_, x_in, L.ln1_w, A.ln1_mean, A.ln1_rstd, N, C, mode, stream_, ln_work_);
  }
  if (mode != GradientMode::Ignore) {
    positions_backward(G.pos, dx_, S(1) / std::sqrt(S(C)), B, T, C, mode, stream_);
    if (mode == GradientMode::Overwrite) zero(G.lnf_w, C);
  }
  linear_backward(blas_, dsrc, G.enc_w, G.enc_b, dx_, src_, W.enc_w, N, c_.src_dim, C, mode);
}

template class DeviceTransformer<float>;
template class DeviceTransformer<double>;

}  // namespace miso::cuda::train
