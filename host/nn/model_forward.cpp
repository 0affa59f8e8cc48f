// model_forward (miso/nn/model.hpp): a whole model's raw standardized outputs, ensembles member by
// member and concatenated along K. The CPU reference of cuda/nn/fused_forward.h's model_forward;
// miso/nn/predictor.hpp builds its input and de-standardizes its output.
#include <algorithm>
#include <cstddef>
#include <memory>
#include <vector>

#include "host/nn/transformer.hpp"
#include "miso/nn/model.hpp"
#include "miso/error.hpp"
#include "miso/parallel.hpp"

namespace miso::nn {

namespace {
constexpr int64_t kKeptTokens = 4096;  // ~1.5 MB of driving activations
}  // namespace

std::shared_ptr<const PackedModel> pack_model(const Model& model) {
  auto packed = std::make_shared<PackedModel>();
  for (const auto& member : model.members) {
    MISO_CHECK(static_cast<int64_t>(member.size()) == param_count(model.config), "pack_model: a member has ", member.size(),
               " parameters, its configuration ", param_count(model.config));
    packed->members.push_back(pack_linears(model.config, member.data()));
  }
  return packed;
}

void model_forward(const Model& model, const float* src, int B, float* out) { model_forward(model, src, B, out, nullptr); }

void model_forward(const Model& model, const float* src, int B, float* out, const PackedModel* packed) {
  const TransformerConfig& c = model.config;
  const int T = c.src_len, KD = c.K * c.out_dim, M = static_cast<int>(model.members.size());
  MISO_CHECK(!packed || static_cast<int>(packed->members.size()) == M, "model_forward: the packed weights are of a model with ",
             packed ? packed->members.size() : 0, " members, this one has ", M);
  // Ensembles: the members shared out whole (each member's own layers then run serially).
  miso::parallel_chunks(M, [&](int64_t m) {
    // Small batches keep their activations' buffers per thread from call to call (at B = 1 a fresh
    // context cost every call its allocations and page faults); large ones allocate per call, so
    // that no thread holds a big batch's hundreds of MB afterwards. A context holds no weights.
    thread_local TransformerContext<float> kept;
    TransformerContext<float> fresh;
    TransformerContext<float>& ctx = static_cast<int64_t>(B) * T <= kKeptTokens ? kept : fresh;
    const PackedLinears<float>* linears = packed ? &packed->members[m] : nullptr;
    if (M == 1) {  // a single member's outputs are already in out's layout
      transformer_forward(c, model.members[m].data(), src, B, out, ctx, nullptr, linears);
      return;
    }
    std::vector<float> part(static_cast<size_t>(B) * T * KD);
    transformer_forward(c, model.members[m].data(), src, B, part.data(), ctx, nullptr, linears);
    for (int bt = 0; bt < B * T; ++bt)
      std::copy(part.begin() + static_cast<std::ptrdiff_t>(bt) * KD, part.begin() + static_cast<std::ptrdiff_t>(bt + 1) * KD,
                out + (static_cast<size_t>(bt) * M + m) * KD);
  });
}

}  // namespace miso::nn
