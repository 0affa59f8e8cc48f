// The fused Transformer forward (cuda/nn/fused_forward.cu) against nn::model_forward (host/nn/, the
// reference) on fresh random weights and inputs per run: every task's configuration, B in
// {1, 7, 64}, K in {1, 32, 128}, an ensemble, and the toy's tanh head; the layered (cuBLAS) path too. Bound, float32:
// ||gpu - cpu|| / ||cpu|| <= 1e-4 and, per element, |gpu - cpu| <= 1e-5 + 1e-4 |cpu|. The output is
// poisoned (NaN) before each launch with a guard tail after it that must stay untouched.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "common/allclose.hpp"
#include "cuda/common/buffer.h"
#include "cuda/device_info.h"
#include "cuda/nn/candidates.h"
#include "cuda/nn/fused_forward.h"
#include "host/nn/scaler.hpp"
#include "host/nn/transformer.hpp"
#include "miso/nn/model.hpp"

namespace miso {
namespace {

void check_forward(const std::string& task, int K, int B, nn::ModelKind kind, int members,
                   cuda::ForwardImpl impl = cuda::ForwardImpl::fused_block_per_problem, cuda::FusedBlockShape shape = {}) {
  if (cuda::visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  std::random_device rd;
  const std::uint64_t seed = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  SCOPED_TRACE(task + " K=" + std::to_string(K) + " B=" + std::to_string(B) + " seed " + std::to_string(seed) + " " +
               cuda::forward_impl_name(impl) + " " + std::to_string(shape.threads) + "x" + std::to_string(shape.rows));
  const nn::TransformerConfig cfg = nn::default_config(task, kind == nn::ModelKind::Ensemble ? 1 : K);
  nn::Model model = nn::make_model(task, cfg, kind, members, seed);
  // Fresh weights beyond the init (biases and LayerNorm weights are 0 / 1 there): perturb all.
  std::mt19937_64 g(seed);
  std::normal_distribution<float> nd(0.f, 0.05f);
  for (auto& w : model.members)
    for (auto& v : w) v += nd(g);
  const int T = cfg.src_len, KD = model.candidates() * cfg.out_dim;
  std::vector<float> src(static_cast<size_t>(B) * T * cfg.src_dim);
  std::normal_distribution<float> sd(0.f, 1.f);
  for (auto& v : src) v = sd(g);
  std::vector<float> ref(static_cast<size_t>(B) * T * KD);
  nn::model_forward(model, src.data(), B, ref.data());

  cuda::DeviceModel dm = cuda::upload_model(model);
  dm.fused_shape = shape;
  cuda::DeviceBuffer<float> d_src(src.size()), d_out(ref.size() + 64);
  d_src.upload(src.data(), src.size());
  d_out.fill_bytes(0xFF);  // NaN everywhere, including the guard tail
  cuda::model_forward(dm, d_src.data(), B, d_out.data(), nullptr, impl);
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
  const std::vector<float> got = d_out.to_host();
  for (size_t i = ref.size(); i < got.size(); ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, &got[i], 4);
    ASSERT_EQ(bits, 0xFFFFFFFFu) << "guard tail overwritten at " << i - ref.size();
  }
  const std::vector<float> out(got.begin(), got.begin() + ref.size());
  EXPECT_TRUE(test::allclose(out, ref, test::Tol{1e-5, 1e-4}));
  double num = 0, den = 0;
  for (size_t i = 0; i < ref.size(); ++i) { num += double(out[i] - ref[i]) * (out[i] - ref[i]); den += double(ref[i]) * ref[i]; }
  EXPECT_LE(std::sqrt(num / den), 1e-4);
  std::cout << "[forward " << cuda::forward_impl_name(impl) << "] " << task << " K=" << K << " B=" << B << " members=" << members
            << " rel. error " << std::sqrt(num / den) << "\n";
}

class FusedForward : public ::testing::TestWithParam<std::tuple<std::string, int, int>> {};
TEST_P(FusedForward, MatchesCpuForward) {
  const auto [task, K, B] = GetParam();
  check_forward(task, K, B, nn::ModelKind::Transformer, 1);
}
INSTANTIATE_TEST_SUITE_P(AllTasks, FusedForward,
                         ::testing::Combine(::testing::Values("toy", "cartpole", "reacher", "driving"),
                                            ::testing::Values(1, 32, 128), ::testing::Values(1, 7, 64)));

TEST(FusedForwardEnsemble, MatchesCpuForward) { check_forward("driving", 1, 7, nn::ModelKind::Ensemble, 5); }
// The default shape is chosen by batch size (fused_forward.h): B = 300 is above the H100's 132 SMs.
TEST(FusedForwardLargeBatch, MatchesCpuForward) { check_forward("driving", 32, 300, nn::ModelKind::Transformer, 1); }

// The layered (cuBLAS) path, same bounds.
class LayeredForward : public ::testing::TestWithParam<std::tuple<std::string, int, int>> {};
TEST_P(LayeredForward, MatchesCpuForward) {
  const auto [task, K, B] = GetParam();
  check_forward(task, K, B, nn::ModelKind::Transformer, 1, cuda::ForwardImpl::layered_cublas);
}
INSTANTIATE_TEST_SUITE_P(AllTasks, LayeredForward,
                         ::testing::Combine(::testing::Values("toy", "cartpole", "reacher", "driving"), ::testing::Values(1, 32),
                                            ::testing::Values(1, 7, 300)));
TEST(LayeredForwardEnsemble, MatchesCpuForward) {
  check_forward("driving", 1, 7, nn::ModelKind::Ensemble, 5, cuda::ForwardImpl::layered_cublas);
}
// Every block shape of the fused kernel (tokens per thread: T = 40 is not a multiple of 8 or 16 rows).
TEST(FusedForwardShapes, EveryShapeMatchesCpuForward) {
  for (const cuda::FusedBlockShape& s : cuda::fused_block_shapes()) {
    check_forward("driving", 32, 3, nn::ModelKind::Transformer, 1, cuda::ForwardImpl::fused_block_per_problem, s);
    check_forward("cartpole", 1, 5, nn::ModelKind::Transformer, 1, cuda::ForwardImpl::fused_block_per_problem, s);
    check_forward("driving", 1, 2, nn::ModelKind::Ensemble, 3, cuda::ForwardImpl::fused_block_per_problem, s);
  }
}

// outputs_to_candidates vs the predictor's loop (host/nn/predictor.cpp) with a random scaler.
TEST(OutputsToCandidates, MatchesPredictorLoop) {
  if (cuda::visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible";
  const int B = 5, H = 40, K = 32, nu = 2;
  std::mt19937_64 g(std::random_device{}());
  std::normal_distribution<float> nd(0.f, 1.f);
  nn::Scaler sc{{0.3, -1.2}, {2.5, 0.7}};
  cuda::ControlScaler cs{};
  for (int d = 0; d < nu; ++d) { cs.mean[d] = float(sc.mean[d]); cs.scale[d] = float(sc.scale[d]); }
  std::vector<float> y(static_cast<size_t>(B) * H * K * nu), ref(y.size());
  for (auto& v : y) v = nd(g);
  for (int b = 0; b < B; ++b)
    for (int t = 0; t < H; ++t)
      for (int k = 0; k < K; ++k)
        for (int d = 0; d < nu; ++d)
          ref[((static_cast<size_t>(b) * K + k) * H + t) * nu + d] =
              float(nn::destandardize(sc, y[((static_cast<size_t>(b) * H + t) * K + k) * nu + d], d));
  cuda::DeviceBuffer<float> d_y(y.size()), d_c(y.size());
  d_y.upload(y.data(), y.size());
  d_c.fill_bytes(0xFF);
  cuda::outputs_to_candidates(d_y.data(), B, H, K, nu, cs, d_c.data(), nullptr);
  EXPECT_TRUE(test::allclose(d_c.to_host(), ref, test::Tol{1e-6, 1e-6}));
}

}  // namespace
}  // namespace miso
