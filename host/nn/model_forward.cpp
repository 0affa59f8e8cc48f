// model_forward (miso/nn/model.hpp): a whole model's raw standardized outputs, ensembles member by
// member and concatenated along K. The CPU reference of cuda/nn/fused_forward.h's model_forward;
// miso/nn/predictor.hpp builds its input and de-standardizes its output.
#include <algorithm>
#include <cstddef>
#include <vector>

#include "host/nn/transformer.hpp"
#include "miso/nn/model.hpp"
#include "miso/parallel.hpp"

namespace miso::nn {

namespace {
constexpr int64_t kKeptTokens = 4096;  // ~1.5 MB of driving activations
}  // namespace

void model_forward(const Model& model, const float* src, int B, float* out) {
  const TransformerConfig& c = model.config;
  const int T = c.src_len, KD = c.K * c.out_dim, M = static_cast<int>(model.members.size());
  // Ensembles: the members shared out whole (each member's own layers then run serially).
  miso::parallel_chunks(M, [&](int64_t m) {
    // Small batches keep their activations' buffers per thread from call to call (at B = 1 a fresh
    // context cost every call its allocations and page faults); large ones allocate per call, so
    // that no thread holds a big batch's hundreds of MB afterwards. A context holds no weights.
    thread_local TransformerContext<float> kept;
    TransformerContext<float> fresh;
    TransformerContext<float>& ctx = static_cast<int64_t>(B) * T <= kKeptTokens ? kept : fresh;
    std::vector<float> part(static_cast<size_t>(B) * T * KD);
    transformer_forward(c, model.members[m].data(), src, B, part.data(), ctx);
    for (int bt = 0; bt < B * T; ++bt)
      std::copy(part.begin() + static_cast<std::ptrdiff_t>(bt) * KD, part.begin() + static_cast<std::ptrdiff_t>(bt + 1) * KD,
                out + (static_cast<size_t>(bt) * M + m) * KD);
  });
}

}  // namespace miso::nn
