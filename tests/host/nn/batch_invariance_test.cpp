// Batch position never changes a result (issue #16, item 7): the CPU Transformer forward gives a
// problem's outputs bit for bit whatever the batch size and wherever the problem sits in the batch.
// Random models (every built-in task's architecture, the toy's 1-wide network, and small odd shapes
// where Eigen would pick other product kernels), random weights with nonzero biases, random inputs;
// B in {1..17, 64, 100}, each batch a rotation of a pool of problems so that every position of
// every batch size is compared with the problem's own B = 1 output (memcmp, not a tolerance).
// Before the forward had its own products (Eigen's GEMM, reductions and exp) this failed for
// cart-pole's 9 tokens, K = 1 heads, small or odd widths, one-token problems and ensembles.
#include <gtest/gtest.h>

#include <omp.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "host/nn/cpu_kernels.hpp"
#include "host/nn/transformer.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"

namespace miso::nn {
namespace {

template <class S>
std::vector<S> random_params(const TransformerConfig& c, uint64_t seed) {
  std::vector<S> p(static_cast<size_t>(param_count(c)));
  init_params(c, p.data(), seed);
  std::mt19937_64 g(seed);
  std::normal_distribution<double> n(0, 0.05);
  for (auto& v : p) v += S(n(g));  // biases and LayerNorm weights off their initial 0 and 1
  return p;
}

template <class S>
std::vector<S> random_inputs(const TransformerConfig& c, int count, uint64_t seed) {
  std::mt19937_64 g(seed);
  std::normal_distribution<double> n(0, 1);
  std::vector<S> v(static_cast<size_t>(count) * c.src_len * c.src_dim);
  for (auto& x : v) x = S(n(g));
  return v;
}

struct Case {
  std::string name;
  TransformerConfig config;
};

std::vector<Case> cases() {
  std::vector<Case> v;
  for (const char* task : {"driving", "cartpole", "reacher", "toy"}) v.push_back({task, default_config(task, 32)});
  v.push_back({"reacher_K1", default_config("reacher", 1)});
  TransformerConfig odd;  // tiny heads and tokens: Eigen's coefficient-based products
  odd.n_layer = 2; odd.n_head = 2; odd.n_embd = 6; odd.src_dim = 3; odd.src_len = 3; odd.out_dim = 1; odd.K = 3;
  v.push_back({"odd", odd});
  TransformerConfig one_token = odd;  // one token per problem: B = 1 is a matrix-vector product in Eigen
  one_token.src_len = 1; one_token.n_embd = 12; one_token.n_head = 3; one_token.K = 5; one_token.out_dim = 2;
  v.push_back({"one_token", one_token});
  TransformerConfig wide = default_config("reacher", 7);  // widths not a multiple of any packet
  wide.n_embd = 36; wide.n_head = 3; wide.n_layer = 1;
  v.push_back({"wide36", wide});
  return v;
}

const std::vector<int>& batch_sizes() {
  static const std::vector<int> b = [] {
    std::vector<int> v;
    for (int i = 1; i <= 17; ++i) v.push_back(i);
    v.push_back(64);
    v.push_back(100);
    return v;
  }();
  return b;
}

// Every problem of the pool alone (B = 1), then every batch size and rotation: bitwise equal rows.
template <class S>
void check_invariance(const Case& cs, uint64_t seed, int* mismatches, double* worst_rel) {
  const TransformerConfig& c = cs.config;
  const int P = 101, T = c.src_len, OUT = c.K * c.out_dim, row = T * OUT, in_row = T * c.src_dim;
  const auto params = random_params<S>(c, seed);
  const auto pool = random_inputs<S>(c, P, seed + 1000);
  std::vector<S> alone(static_cast<size_t>(P) * row);
  TransformerContext<S> ctx;
  for (int i = 0; i < P; ++i)
    transformer_forward(c, params.data(), pool.data() + static_cast<size_t>(i) * in_row, 1, alone.data() + static_cast<size_t>(i) * row, ctx);
  // The second rotation runs on weights packed once (pack_linears): they must give the same bits.
  const PackedLinears<S> packed = pack_linears(c, params.data());
  for (int B : batch_sizes()) {
    // Rotations: with 2 shifts per size every position sees different problems.
    for (int shift : {0, 37}) {
      std::vector<S> src(static_cast<size_t>(B) * in_row), out(static_cast<size_t>(B) * row);
      for (int b = 0; b < B; ++b) {
        const int i = (b + shift) % P;
        std::memcpy(src.data() + static_cast<size_t>(b) * in_row, pool.data() + static_cast<size_t>(i) * in_row, sizeof(S) * in_row);
      }
      transformer_forward(c, params.data(), src.data(), B, out.data(), ctx, nullptr, shift ? &packed : nullptr);
      for (int b = 0; b < B; ++b) {
        const int i = (b + shift) % P;
        const S* got = out.data() + static_cast<size_t>(b) * row;
        const S* want = alone.data() + static_cast<size_t>(i) * row;
        if (std::memcmp(got, want, sizeof(S) * row) == 0) continue;
        ++*mismatches;
        for (int k = 0; k < row; ++k)
          if (got[k] != want[k])
            *worst_rel = std::max(*worst_rel, std::abs(double(got[k]) - double(want[k])) / std::max(1e-30, std::abs(double(want[k]))));
        if (*mismatches <= 5)
          ADD_FAILURE() << cs.name << " (seed " << seed << "): problem " << i << " at position " << b << " of a batch of " << B
                        << " differs from its B = 1 output" << (shift ? " (packed weights)" : "");
      }
    }
  }
}

class BatchInvariance : public ::testing::TestWithParam<int> {};

TEST_P(BatchInvariance, EveryPositionOfEveryBatchSizeGivesTheBatchOfOnesBits) {
  const Case cs = cases()[static_cast<size_t>(GetParam())];
  int mismatches = 0;
  double worst = 0;
  // Several random models in float (the one model_forward runs), one in double; the paper-size
  // driving model (40 tokens, 4 layers) is the slowest, so it gets one of each.
  // Float on each set of CPU kernels this machine has (host/nn/cpu_kernels.hpp): both must hold it.
  const int float_models = cs.name == "driving" ? 1 : 3;
  const CpuKernels before = cpu_kernels();
  std::vector<CpuKernels> sets{CpuKernels::Generic};
  if (cpu_has_avx2_fma()) sets.push_back(CpuKernels::Avx2Fma);
  for (CpuKernels k : sets) {
    set_cpu_kernels(k);
    for (int seed = 1; seed <= float_models; ++seed) check_invariance<float>(cs, static_cast<uint64_t>(seed), &mismatches, &worst);
  }
  set_cpu_kernels(before);
  check_invariance<double>(cs, 4, &mismatches, &worst);
  EXPECT_EQ(mismatches, 0) << cs.name << ": " << mismatches << " problem rows differ from B = 1, worst relative difference " << worst
                           << " (OpenMP threads " << omp_get_max_threads() << ", AVX2 kernels " << (cpu_has_avx2_fma() ? "tested too" : "absent") << ")";
}
INSTANTIATE_TEST_SUITE_P(Models, BatchInvariance, ::testing::Range(0, static_cast<int>(cases().size())),
                         [](const ::testing::TestParamInfo<int>& i) { return cases()[static_cast<size_t>(i.param)].name; });

// The same through model_forward, where ensembles run one member per thread, and with 1 thread;
// the batches on weights packed once (pack_model), the B = 1 rows without.
TEST(BatchInvariance, ModelForwardOfAnEnsembleAndOneThread) {
  const Model m = make_model("cartpole", default_config("cartpole", 1), ModelKind::Ensemble, 4, 9);
  const TransformerConfig& c = m.config;
  const int P = 40, row = c.src_len * m.candidates() * c.out_dim, in_row = c.src_len * c.src_dim;
  const auto pool = random_inputs<float>(c, P, 77);
  std::vector<float> alone(static_cast<size_t>(P) * row);
  for (int i = 0; i < P; ++i) model_forward(m, pool.data() + static_cast<size_t>(i) * in_row, 1, alone.data() + static_cast<size_t>(i) * row);
  const auto packed = pack_model(m);
  const int threads = omp_get_max_threads();
  for (int nt : {1, threads}) {
    omp_set_num_threads(nt);
    for (int B : {3, 13, 40}) {
      std::vector<float> out(static_cast<size_t>(B) * row);
      model_forward(m, pool.data() + static_cast<size_t>(P - B) * in_row, B, out.data(), packed.get());
      for (int b = 0; b < B; ++b)
        EXPECT_TRUE(std::memcmp(out.data() + static_cast<size_t>(b) * row, alone.data() + static_cast<size_t>(P - B + b) * row, sizeof(float) * row) == 0)
            << "problem " << P - B + b << " at position " << b << " of " << B << " with " << nt << " threads";
    }
  }
  omp_set_num_threads(threads);
}

// Packed weights belong to the model they were packed from: another model's, or another member
// count, is refused rather than silently used.
TEST(BatchInvariance, PackedWeightsOfAnotherModelAreRefused) {
  const Model a = make_model("cartpole", default_config("cartpole", 4), ModelKind::Transformer, 1, 1);
  const Model b = make_model("cartpole", default_config("cartpole", 4), ModelKind::Transformer, 1, 2);
  const Model e = make_model("cartpole", default_config("cartpole", 1), ModelKind::Ensemble, 3, 3);
  const auto pa = pack_model(a);
  std::vector<float> src(static_cast<size_t>(a.config.src_len) * a.config.src_dim, 0.5f);
  std::vector<float> out(static_cast<size_t>(a.config.src_len) * e.candidates() * a.config.out_dim * 4);
  EXPECT_NO_THROW(model_forward(a, src.data(), 1, out.data(), pa.get()));
  EXPECT_THROW(model_forward(b, src.data(), 1, out.data(), pa.get()), miso::Error);
  EXPECT_THROW(model_forward(e, src.data(), 1, out.data(), pa.get()), miso::Error);
}

}  // namespace
}  // namespace miso::nn
