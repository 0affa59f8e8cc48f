// GPU training against the CPU: DeviceTransformer's forward and backward vs transformer_forward /
// transformer_backward (double: every value within 1e-10 relative, as the only differences are
// summation orders of cuBLAS vs Eigen; float at the paper's driving size: relative error of each
// tensor's norm <= 1e-4, the fused forward's bound), in train mode with the CPU's dropout masks
// and in eval mode; the whole trainer on backend cuda vs cpu (loss histories and parameters, bounds
// below); same seed twice -> same bits on the GPU; an interrupted GPU run resumed from its checkpoint
// -> the bits of an uninterrupted one. GTEST_SKIP() when no GPU is visible.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "common/synthetic_cartpole.hpp"
#include "cuda/common/buffer.h"
#include "cuda/device_info.h"
#include "cuda/nn/loss.h"
#include "cuda/nn/train_device.h"
#include "cuda/nn/transformer_train.h"
#include "host/nn/model_file.hpp"
#include "host/nn/trainer.hpp"
#include "host/nn/transformer.hpp"

namespace miso {
namespace {

#define MISO_SKIP_WITHOUT_GPU() \
  if (cuda::visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible"

uint64_t fresh_seed() {
  std::random_device rd;
  return (static_cast<uint64_t>(rd()) << 32) ^ rd();
}

template <class S>
std::vector<S> random_vector(size_t n, std::mt19937_64& g, double sd) {
  std::normal_distribution<double> nd(0, sd);
  std::vector<S> v(n);
  for (auto& x : v) x = static_cast<S>(nd(g));
  return v;
}

template <class S>
std::vector<S> on_host(const cuda::DeviceBuffer<S>& d) {
  MISO_CUDA_CHECK(cudaDeviceSynchronize());
  return d.to_host();
}

// max_i |a_i - b_i| / (atol + rtol |b_i|) <= 1, NaN failing.
template <class S>
::testing::AssertionResult close(const std::vector<S>& a, const std::vector<S>& b, double atol, double rtol, const char* what) {
  if (a.size() != b.size()) return ::testing::AssertionFailure() << what << ": sizes " << a.size() << " vs " << b.size();
  for (size_t i = 0; i < a.size(); ++i) {
    const double d = std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i]));
    if (!(d <= atol + rtol * std::abs(static_cast<double>(b[i]))))
      return ::testing::AssertionFailure() << what << "[" << i << "]: gpu " << a[i] << " cpu " << b[i];
  }
  return ::testing::AssertionSuccess();
}
// ||a - b|| / ||b|| <= bound over [off, off + n).
template <class S>
::testing::AssertionResult norm_close(const std::vector<S>& a, const std::vector<S>& b, size_t off, size_t n, double bound,
                                      const std::string& what) {
  double num = 0, den = 0;
  for (size_t i = off; i < off + n; ++i) {
    const double d = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    num += d * d;
    den += static_cast<double>(b[i]) * b[i];
  }
  const double rel = den > 0 ? std::sqrt(num / den) : std::sqrt(num);
  if (rel <= bound) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << what << ": relative error " << rel << " > " << bound;
}

// One forward (train or eval) and backward (Overwrite, then Accumulate onto it) on both sides.
template <class S>
void check_transformer(nn::TransformerConfig c, int B, bool train, double tol_elem, double tol_norm) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed) + " B=" + std::to_string(B) + (train ? " train" : " eval"));
  std::mt19937_64 g(seed);
  const int64_t P = nn::param_count(c);
  std::vector<S> params(static_cast<size_t>(P));
  nn::init_params(c, params.data(), seed);
  for (auto& p : params) p += static_cast<S>(std::normal_distribution<double>(0, 0.05)(g));  // biases and LN weights too
  const int T = c.src_len, OUT = c.K * c.out_dim;
  const auto src = random_vector<S>(static_cast<size_t>(B) * T * c.src_dim, g, 1.0);
  const auto dout = random_vector<S>(static_cast<size_t>(B) * T * OUT, g, 1.0);
  const nn::DropoutRng drop{seed ^ 0x5EEDull, 7, 3};
  // CPU
  nn::TransformerContext<S> ctx;
  std::vector<S> out(dout.size()), grads(static_cast<size_t>(P)), dsrc(src.size(), S(0.5));
  nn::transformer_forward(c, params.data(), src.data(), B, out.data(), ctx, train ? &drop : nullptr);
  nn::transformer_backward(c, params.data(), ctx, dout.data(), grads.data(), nn::GradientMode::Overwrite, dsrc.data());
  std::vector<S> grads2 = grads;
  nn::transformer_backward(c, params.data(), ctx, dout.data(), grads2.data(), nn::GradientMode::Accumulate);
  // GPU
  cuda::Stream stream;
  cuda::train::DeviceTransformer<S> net(c, stream.get());
  cuda::DeviceBuffer<S> d_params(params.size()), d_src(src.size()), d_out(out.size()), d_dout(dout.size()), d_grads(params.size()),
      d_dsrc(src.size());
  d_params.upload(params.data(), params.size(), stream.get());
  d_src.upload(src.data(), src.size(), stream.get());
  d_dout.upload(dout.data(), dout.size(), stream.get());
  const std::vector<S> half(src.size(), S(0.5));
  d_dsrc.upload(half.data(), half.size(), stream.get());
  d_out.fill_bytes(0xFF, stream.get());
  d_grads.fill_bytes(0xFF, stream.get());
  net.forward(d_params.data(), d_src.data(), B, d_out.data(), train ? &drop : nullptr);
  net.backward(d_params.data(), d_dout.data(), d_grads.data(), nn::GradientMode::Overwrite, d_dsrc.data());
  const auto g_out = on_host(d_out), g_grads = on_host(d_grads), g_dsrc = on_host(d_dsrc);
  net.backward(d_params.data(), d_dout.data(), d_grads.data(), nn::GradientMode::Accumulate);
  const auto g_grads2 = on_host(d_grads);

  EXPECT_TRUE(close(g_out, out, tol_elem, tol_elem, "out"));
  EXPECT_TRUE(norm_close(g_out, out, 0, out.size(), tol_norm, "out"));
  EXPECT_TRUE(norm_close(g_dsrc, dsrc, 0, dsrc.size(), tol_norm, "dsrc"));
  for (const nn::ParamSpec& p : nn::param_layout(c)) {
    EXPECT_TRUE(norm_close(g_grads, grads, p.offset, p.size, tol_norm, "grad " + p.name));
    EXPECT_TRUE(norm_close(g_grads2, grads2, p.offset, p.size, tol_norm, "accumulated grad " + p.name));
  }
  if (tol_elem < 1e-8) EXPECT_TRUE(close(g_grads, grads, tol_elem, tol_elem, "grads"));
}

nn::TransformerConfig small_config() {
  nn::TransformerConfig c = nn::default_config("cartpole", 3);
  c.n_layer = 2;
  c.n_embd = 12;
  c.n_head = 3;
  c.dropout = 0.2;
  return c;
}

TEST(DeviceTransformer, MatchesCpuInDouble) {
  MISO_SKIP_WITHOUT_GPU();
  for (bool train : {false, true})
    for (int B : {1, 5, 33}) check_transformer<double>(small_config(), B, train, 1e-10, 1e-11);
  nn::TransformerConfig toy = nn::default_config("toy", 4);  // tanh outputs, width 1
  check_transformer<double>(toy, 9, false, 1e-10, 1e-11);
}

TEST(DeviceTransformer, MatchesCpuInFloatAtTheDrivingSize) {
  MISO_SKIP_WITHOUT_GPU();
  const nn::TransformerConfig c = nn::default_config("driving", 32);  // 4 layers, width 64, T 40
  check_transformer<float>(c, 64, true, 1e30, 1e-4);
  check_transformer<float>(c, 7, false, 1e30, 1e-4);
}

void register_gpu_training() {
  cuda::train::register_builtin_loss_kernels();
  cuda::train::register_train_engine();
}

std::string tmp_path(const std::string& name) {
  return ::testing::TempDir() + "/cuda_tr_" + std::to_string(::getpid()) + "_" + name;
}

nn::TrainOptions small_options(Backend backend) {
  nn::TrainOptions o;
  o.task = "cartpole";
  o.config = nn::default_config("cartpole", 4);
  o.config.n_layer = 2;
  o.config.n_embd = 16;
  o.loss = nn::LossKind::Mix;
  o.weights = nn::default_loss_weights("cartpole", nn::LossKind::Mix);
  o.weights.state = 1;  // the state loss runs through the device dynamics and adjoint
  o.batch = 16;
  o.lr = 3e-3;
  o.seed = 5;
  o.val_every = 2;
  o.epochs = 4;
  o.backend = backend;
  return o;
}

std::vector<float> flat(const nn::Model& m) {
  std::vector<float> v;
  for (const auto& w : m.members) v.insert(v.end(), w.begin(), w.end());
  return v;
}

// The GPU trainer follows the CPU trainer: every epoch's training and validation loss within 1e-3
// relative (float rounding differs: cuBLAS vs Eigen orders, device vs glibc tanh/erf/exp), and the
// final parameters within 1e-2 relative in norm (AdamW's normalized steps turn a rounding-level
// difference in a near-zero gradient into up to 2 lr in that parameter, so parameters drift apart
// far faster than losses; a wrong gather, scaling, mask or update moves the losses by far more).
void expect_trainers_agree(nn::TrainOptions o) {
  register_gpu_training();
  const io::Dataset d = test::synthetic_cartpole(150, 11);
  o.backend = Backend::Cpu;
  const nn::TrainResult cpu = nn::train_model(d, o);
  o.backend = Backend::Cuda;
  const nn::TrainResult gpu = nn::train_model(d, o);
  ASSERT_EQ(cpu.history.size(), gpu.history.size());
  double worst_loss = 0;
  for (size_t e = 0; e < cpu.history.size(); ++e)
    worst_loss = std::max(worst_loss, std::abs(gpu.history[e].train_loss / cpu.history[e].train_loss - 1));
  for (size_t e = 0; e < cpu.history.size(); ++e) {
    SCOPED_TRACE("epoch " + std::to_string(e + 1));
    EXPECT_NEAR(gpu.history[e].train_loss, cpu.history[e].train_loss, 1e-3 * std::abs(cpu.history[e].train_loss));
    ASSERT_EQ(gpu.history[e].validated, cpu.history[e].validated);
    if (!cpu.history[e].validated) continue;
    EXPECT_NEAR(gpu.history[e].val.total, cpu.history[e].val.total, 1e-3 * std::abs(cpu.history[e].val.total));
    EXPECT_NEAR(gpu.history[e].val.state, cpu.history[e].val.state, 1e-3 * std::abs(cpu.history[e].val.state));
  }
  const auto pc = flat(cpu.last), pg = flat(gpu.last);
  EXPECT_TRUE(norm_close(pg, pc, 0, pc.size(), 1e-2, "final parameters"));
  double num = 0, den = 0;
  for (size_t i = 0; i < pc.size(); ++i) { num += double(pg[i] - pc[i]) * (pg[i] - pc[i]); den += double(pc[i]) * pc[i]; }
  std::printf("[train parity] %zu epochs: worst train-loss relative difference %.3g, final parameters %.3g (relative norm)\n",
              cpu.history.size(), worst_loss, std::sqrt(num / den));
  for (float v : pg) ASSERT_TRUE(std::isfinite(v));
}

TEST(CudaTrainer, FollowsTheCpuTrainer) {
  MISO_SKIP_WITHOUT_GPU();
  expect_trainers_agree(small_options(Backend::Cuda));
}

TEST(CudaTrainer, FollowsTheCpuTrainerForAnEnsemble) {
  MISO_SKIP_WITHOUT_GPU();
  nn::TrainOptions o = small_options(Backend::Cuda);
  o.kind = nn::ModelKind::Ensemble;
  o.members = 3;
  o.config.K = 1;
  o.loss = nn::LossKind::None;
  o.weights = nn::default_loss_weights("cartpole", nn::LossKind::None);
  expect_trainers_agree(o);
}

TEST(CudaTrainer, SameSeedSameBitsAndResumeEqualsUninterrupted) {
  MISO_SKIP_WITHOUT_GPU();
  register_gpu_training();
  const io::Dataset d = test::synthetic_cartpole(120, 12);
  nn::TrainOptions o = small_options(Backend::Cuda);
  const nn::TrainResult a = nn::train_model(d, o);
  const nn::TrainResult b = nn::train_model(d, o);
  const auto pa = flat(a.last), pb = flat(b.last);
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_EQ(0, std::memcmp(pa.data(), pb.data(), pa.size() * sizeof(float))) << "two GPU runs with one seed differ";

  nn::TrainOptions first = o;
  first.checkpoint = tmp_path("ckpt.safetensors");
  first.stop_after_epochs = 2;
  nn::train_model(d, first);
  nn::TrainOptions rest = o;
  rest.resume = first.checkpoint;
  const nn::TrainResult c = nn::train_model(d, rest);
  const auto pc = flat(c.last);
  EXPECT_EQ(0, std::memcmp(pa.data(), pc.data(), pa.size() * sizeof(float))) << "resumed GPU run differs from the uninterrupted one";
  EXPECT_EQ(c.epochs_done, o.epochs);
  std::remove(first.checkpoint.c_str());
}

}  // namespace
}  // namespace miso
