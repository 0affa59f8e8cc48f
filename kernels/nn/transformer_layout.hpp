// The Transformer's parameter layout, defined once: where each tensor of one member's flat
// parameter (or gradient) array starts. The order is the PyTorch state_dict's (spec/reference.md
// §1), which model files keep on disk: src_enc (weight, bias), time_emb, then per layer ln_1,
// c_attn, c_proj, ln_2, c_fc, mlp.c_proj, then ln_f (unused), dec (weight, bias). Linear weights are
// torch's (out, in). Read by host/nn/transformer.cpp (param_layout's offsets, carve_tensors) and
// cuda/nn/fused_forward.cu (the fused kernel's offsets).
#pragma once

#include <stdint.h>

#include "kernels/common/hd.hpp"

namespace miso::nn {

//! Offsets in scalars within one member. Layer l's tensors start at layer(l); ln1 ... mlp are
//! offsets within a layer. I: int64_t, or __int128 where the sizes come from an unchecked file.
template <class I>
struct BasicTransformerParamLayout {
  I enc_w;  //!< (C, src_dim)
  I enc_b;  //!< (C)
  I pos;    //!< (src_len, C)
  I layers, layer_stride;
  I ln1;    //!< (C)
  I qkv;    //!< (3C, C)
  I proj;   //!< (C, C)
  I ln2;    //!< (C)
  I fc;     //!< (4C, C)
  I mlp;    //!< (C, 4C)
  I lnf;    //!< (C), constructed by the reference but never used
  I dec_w;  //!< (out, C), out = K * out_dim
  I dec_b;  //!< (out)
  I count;  //!< parameters per member
  MISO_HD constexpr I layer(I l) const { return layers + l * layer_stride; }
};
using TransformerParamLayout = BasicTransformerParamLayout<int64_t>;

//! The layout for width C = n_embd, n_layer layers, inputs (src_len, src_dim) and out = K * out_dim outputs per token.
template <class I = int64_t>
MISO_HD constexpr BasicTransformerParamLayout<I> transformer_param_layout(I src_dim, I src_len, I C, I n_layer, I out) {
  BasicTransformerParamLayout<I> p{};
  I off = 0;
  p.enc_w = off, off += C * src_dim;
  p.enc_b = off, off += C;
  p.pos = off, off += src_len * C;
  I in = 0;  // within one layer
  p.ln1 = in, in += C;
  p.qkv = in, in += 3 * C * C;
  p.proj = in, in += C * C;
  p.ln2 = in, in += C;
  p.fc = in, in += 4 * C * C;
  p.mlp = in, in += C * 4 * C;
  p.layers = off, p.layer_stride = in, off += n_layer * in;
  p.lnf = off, off += C;
  p.dec_w = off, off += out * C;
  p.dec_b = off, off += out;
  p.count = off;
  return p;
}

}  // namespace miso::nn
