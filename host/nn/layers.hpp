// The Transformer's layers as paired *_forward / *_backward functions on row-major float or double
// arrays (llm.c style; Eigen does the products). Shapes: N rows (N = B*T), C channels, B batch,
// T tokens, NH heads. Backward functions ACCUMULATE into the input gradient (dinp +=), and treat
// the parameter gradients per GradientMode. Explicitly instantiated for float and double.
// The Transformer (transformer.cpp) and the gradient checks (tests/host/nn/layers_test.cpp) use these.
#pragma once

#include <cstdint>

namespace miso::nn {

//! What a backward pass does with the parameter gradients (tiny-cuda-nn's GradientMode).
enum class GradientMode { Ignore, Overwrite, Accumulate };

//! out (N, OC) = inp (N, IC) W^T + b. w: (OC, IC) as torch's nn.Linear; b: (OC) or nullptr.
template <class S>
void linear_forward(S* out, const S* inp, const S* w, const S* b, int N, int IC, int OC);
//! W as linear_forward's products read it, for a weight used many times: wt (IC, linear_packed_stride(OC))
//! = W^T, zero in the padding columns. linear_forward_packed(out, inp, wt, ...) is linear_forward bit for bit.
template <class S>
int linear_packed_stride(int OC);
template <class S>
void linear_pack_weight(S* wt, const S* w, int OC, int IC);
template <class S>
void linear_forward_packed(S* out, const S* inp, const S* wt, const S* b, int N, int IC, int OC);
//! dinp (N, IC) += dout W (dinp may be nullptr); dw (OC, IC) <- dout^T inp; db (OC) <- column sums.
template <class S>
void linear_backward(S* dinp, S* dw, S* db, const S* dout, const S* inp, const S* w, int N, int IC, int OC, GradientMode mode);

//! LayerNorm without bias, eps 1e-5: out (N, C) = (inp - mean) * rstd * w; caches mean (N), rstd (N).
template <class S>
void layernorm_forward(S* out, S* mean, S* rstd, const S* inp, const S* w, int N, int C);
template <class S>
void layernorm_backward(S* dinp, S* dw, const S* dout, const S* inp, const S* w, const S* mean, const S* rstd, int N, int C,
                        GradientMode mode);

//! Exact-erf GELU, elementwise over n values.
template <class S>
void gelu_forward(S* out, const S* inp, int64_t n);
template <class S>
void gelu_backward(S* dinp, const S* inp, const S* dout, int64_t n);

//! Non-causal multi-head self-attention core (no projections): qkv (B, T, 3C) holds q | k | v,
//! head h uses channels [h*hd, (h+1)*hd) of each; att (B, NH, T, T) receives softmax(q k^T / sqrt(hd));
//! att_mask (B, NH, T, T) or nullptr: dropout multipliers applied to att before att v; out (B, T, C).
template <class S>
void attention_forward(S* out, S* att, const S* qkv, const S* att_mask, int B, int T, int C, int NH);
//! attention_forward without dropout for the query rows [r0, r1) of the B*T rows only: their rows of
//! out and of att (every key's k and v read), the same values as the whole call gives them.
template <class S>
void attention_forward_rows(S* out, S* att, const S* qkv, int B, int T, int C, int NH, int64_t r0, int64_t r1);
//! dqkv (B, T, 3C) += the gradient of out w.r.t. qkv, given dout (B, T, C) and the forward's att.
template <class S>
void attention_backward(S* dqkv, const S* dout, const S* qkv, const S* att, const S* att_mask, int B, int T, int C, int NH);

//! Inverted dropout multipliers: mask[i] = 0 with probability p, else 1/(1-p); a pure function of
//! (seed, stream, site, i) through Philox, so it does not depend on threads or call order.
//! mask[i] is element first + i of the stream, so a slice of a batch gets the whole batch's masks.
template <class S>
void dropout_mask(S* mask, int64_t n, double p, uint64_t seed, uint32_t stream, uint32_t site, int64_t first = 0);
//! out = inp * mask (elementwise; out may alias inp). Backward: dinp += dout * mask.
template <class S>
void dropout_forward(S* out, const S* inp, const S* mask, int64_t n);
template <class S>
void dropout_backward(S* dinp, const S* dout, const S* mask, int64_t n);

}  // namespace miso::nn
