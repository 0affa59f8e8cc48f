// The multi-output Transformer on the CPU (reference.md §1): parameter layout under the PyTorch
// state_dict names, initialization, and the whole-network forward (caching what backward needs)
// and backward, built from host/nn/layers.hpp. Templated on the scalar; float and double instantiated.
// Tested against the reference fixtures and central differences in tests/host/nn/transformer_test.cpp.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/nn/layers.hpp"
#include "kernels/nn/transformer_layout.hpp"
#include "miso/nn/model.hpp"

namespace miso::nn {

//! The flat parameter layout of a configuration (the one definition: kernels/nn/transformer_layout.hpp).
template <class I = int64_t>
BasicTransformerParamLayout<I> transformer_param_layout(const TransformerConfig& c) {
  return transformer_param_layout<I>(c.src_dim, c.src_len, c.n_embd, c.n_layer, static_cast<I>(c.K) * c.out_dim);
}

//! One parameter tensor in the flat array: its state_dict name, shape and offset.
struct ParamSpec {
  std::string name;
  std::vector<int64_t> shape;
  int64_t offset = 0, size = 0;
  bool trainable = true;  //!< false for ln_f (constructed by the reference but never used: no gradient)
};
//! Every tensor in state_dict order, offsets from transformer_param_layout.
std::vector<ParamSpec> param_layout(const TransformerConfig& cfg);
int64_t param_count(const TransformerConfig& cfg);
//! Throws miso::Error unless the configuration is usable (positive sizes, n_embd divisible by n_head).
void check_config(const TransformerConfig& cfg);

//! Named pointers into one flat parameter (or gradient) array, llm.c style.
template <class P>
struct TransformerTensors {
  P enc_w;  //!< (C, src_dim)
  P enc_b;  //!< (C)
  P pos;    //!< (src_len, C)
  struct Layer {
    P ln1_w;   //!< (C)
    P qkv_w;   //!< (3C, C)
    P proj_w;  //!< (C, C)
    P ln2_w;   //!< (C)
    P fc_w;    //!< (4C, C)
    P mlp_w;   //!< (C, 4C)
  };
  std::vector<Layer> layers;
  P lnf_w;  //!< (C), unused
  P dec_w;  //!< (K*out_dim, C)
  P dec_b;  //!< (K*out_dim)
};
template <class P>
TransformerTensors<P> carve_tensors(const TransformerConfig& cfg, P base);

//! Xavier-normal Linear weights, zero biases, N(0, 0.02) positions, unit LayerNorm weights, from
//! Philox keyed by seed (one stream per tensor). params: (param_count(cfg)).
template <class S>
void init_params(const TransformerConfig& cfg, S* params, uint64_t seed);

//! Dropout randomness for one training step: masks are a function of (seed, step, site, index).
struct DropoutRng {
  uint64_t seed = 0;
  uint32_t step = 0;
  int64_t first_row = 0;  //!< batch row of this call's first sample (a data-parallel slice of a batch)
};

//! What forward caches for backward (sized for B on first use; reused across calls).
template <class S>
struct TransformerContext {
  int B = 0;
  bool training = false;
  struct Layer {
    std::vector<S> ln1, ln1_mean, ln1_rstd, qkv, att, att_mask, atty, proj_mask, res1;
    std::vector<S> ln2, ln2_mean, ln2_rstd, fch, fch_gelu, mlp_mask, res2;
  };
  std::vector<S> src;     //!< (B, T, src_dim) copy of the input
  std::vector<S> x0;      //!< (B, T, C) embedding + positions
  std::vector<Layer> layers;
  std::vector<S> out;     //!< (B, T, K*out_dim) final output (after tanh if any)
  std::vector<S> scratch; //!< backward work space
};

//! The Linear weights of one parameter array packed once for linear_forward_packed (offsets into
//! data), with the array they were packed from: a forward given them with other weights refuses.
template <class S>
struct PackedLinears {
  const S* source = nullptr;
  int64_t source_count = 0;
  std::vector<S> data;
  int64_t enc = 0, dec = 0;
  struct Layer {
    int64_t qkv = 0, proj = 0, fc = 0, mlp = 0;
  };
  std::vector<Layer> layers;
};
template <class S>
PackedLinears<S> pack_linears(const TransformerConfig& cfg, const S* params);

//! miso/nn/model.hpp's PackedModel: each member's packed Linears.
struct PackedModel {
  std::vector<PackedLinears<float>> members;
};

//! out (B, T, K, out_dim) for src (B, T, src_dim), T = cfg.src_len. dropout == nullptr (or
//! cfg.dropout == 0): eval mode. ctx receives the activations. packed: params' Linear weights packed
//! by pack_linears (the same outputs, bit for bit, without repacking them); nullptr: packed per call.
template <class S>
void transformer_forward(const TransformerConfig& cfg, const S* params, const S* src, int B, S* out, TransformerContext<S>& ctx,
                         const DropoutRng* dropout = nullptr, const PackedLinears<S>* packed = nullptr);
//! Gradients of sum(dout * out) for the last forward in ctx: grads (param_count) per mode (ln_f's
//! gradient is zero); dsrc (B, T, src_dim) += input gradient unless nullptr.
template <class S>
void transformer_backward(const TransformerConfig& cfg, const S* params, TransformerContext<S>& ctx, const S* dout, S* grads,
                          GradientMode mode, S* dsrc = nullptr);

}  // namespace miso::nn
