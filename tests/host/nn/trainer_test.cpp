// Training: the loss goes down on a small synthetic set; an interrupted run resumed from its
// checkpoint ends with the same bits as an uninterrupted one; AdamW matches torch's arithmetic.
#include "host/nn/trainer.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <random>

#include "host/nn/adamw.hpp"
#include "host/nn/model_file.hpp"
#include "host/nn/scaler.hpp"
#include "common/synthetic_cartpole.hpp"

namespace miso::nn {
namespace {

using test::synthetic_cartpole;

std::string tmp_path(const std::string& name) { return ::testing::TempDir() + "/tr_" + std::to_string(::getpid()) + "_" + name; }

TrainOptions small_options() {
  TrainOptions o;
  o.task = "cartpole";
  o.config = default_config("cartpole", 4);
  o.config.n_layer = 1;
  o.config.n_embd = 16;
  o.loss = LossKind::Mix;
  o.weights = default_loss_weights("cartpole", LossKind::Mix);
  o.batch = 16;
  o.lr = 3e-3;
  o.seed = 3;
  o.val_every = 2;
  return o;
}

TEST(Trainer, ReducesTheLossOnASmallSyntheticSet) {
  const io::Dataset d = synthetic_cartpole(200, 1);
  TrainOptions o = small_options();
  o.loss = LossKind::Wta;
  o.weights = default_loss_weights("cartpole", LossKind::Wta);
  o.epochs = 30;
  o.val_every = 29;
  const TrainResult r = train_model(d, o);
  ASSERT_EQ(r.history.size(), 30u);
  ASSERT_TRUE(r.history.front().validated);
  ASSERT_TRUE(r.history.back().validated);
  std::printf("train loss %.4f -> %.4f, val total %.4f -> %.4f (%.0f samples/s)\n", r.history.front().train_loss,
              r.history.back().train_loss, r.history.front().val.total, r.history.back().val.total, r.samples_per_s);
  EXPECT_LT(r.history.back().train_loss, 0.5 * r.history.front().train_loss);
  EXPECT_LT(r.history.back().val.total, 0.5 * r.history.front().val.total);
  EXPECT_EQ(r.best.scalers.input_trajectory.mean.size(), 1u);
}

TEST(Trainer, ResumeEqualsUninterruptedTrainingBitForBit) {
  const io::Dataset d = synthetic_cartpole(50, 2);
  TrainOptions o = small_options();
  o.config.dropout = 0.1;  // dropout masks must replay too
  o.epochs = 7;
  o.checkpoint = tmp_path("full.ckpt");
  const TrainResult full = train_model(d, o);

  TrainOptions a = o;
  a.checkpoint = tmp_path("part.ckpt");
  a.stop_after_epochs = 5;  // interrupted after epoch 5; the last checkpoint is epoch 4's
  const TrainResult part = train_model(d, a);
  EXPECT_EQ(part.epochs_done, 5);
  TrainOptions b = o;
  b.checkpoint = tmp_path("part.ckpt");
  b.resume = tmp_path("part.ckpt");
  const TrainResult resumed = train_model(d, b);
  EXPECT_EQ(resumed.history.size(), 3u);  // epochs 5, 6, 7
  ASSERT_EQ(resumed.last.members.size(), full.last.members.size());
  const auto& x = full.last.members[0];
  const auto& y = resumed.last.members[0];
  ASSERT_EQ(x.size(), y.size());
  EXPECT_EQ(0, std::memcmp(x.data(), y.data(), x.size() * sizeof(float)));
  EXPECT_EQ(0, std::memcmp(full.best.members[0].data(), resumed.best.members[0].data(), x.size() * sizeof(float)));
  EXPECT_EQ(full.history.back().val.total, resumed.history.back().val.total);
  // A different seed gives different weights (the comparison above is not vacuous).
  TrainOptions c = o;
  c.seed = 4;
  c.checkpoint.clear();
  c.epochs = 1;
  const TrainResult other = train_model(d, c);
  EXPECT_NE(0, std::memcmp(other.last.members[0].data(), x.data(), x.size() * sizeof(float)));
}

TEST(Trainer, TrainsAnEnsembleOfSingleOutputModels) {
  const io::Dataset d = synthetic_cartpole(40, 5);
  TrainOptions o = small_options();
  o.kind = ModelKind::Ensemble;
  o.members = 3;
  o.config.K = 1;
  o.loss = LossKind::None;
  o.weights = default_loss_weights("cartpole", LossKind::None);
  o.epochs = 3;
  o.best_out = tmp_path("ens.safetensors");
  const TrainResult r = train_model(d, o);
  EXPECT_EQ(r.best.candidates(), 3);
  const Model back = load_model(o.best_out);
  EXPECT_EQ(back.kind, ModelKind::Ensemble);
  EXPECT_EQ(back.members.size(), 3u);
  EXPECT_NE(back.members[0], back.members[1]);  // different seeds
}

TEST(AdamW, MatchesTorchArithmeticOnAScalar) {
  // torch.optim.AdamW(lr=0.1, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.01), p = 1, grads 0.5 then -0.2:
  // step 1: p = 1*(1-0.001) = 0.999; m = 0.05; v = 0.00025; denom = sqrt(v)/sqrt(0.001) + eps = 0.5 + 1e-8;
  //         p -= 0.1/0.1 * 0.05/denom -> 0.999 - 0.09999999800000004 = 0.899000002
  TransformerConfig c;
  c.n_layer = 0; c.n_embd = 1; c.n_head = 1; c.src_dim = 1; c.src_len = 1; c.out_dim = 1; c.K = 1;
  std::vector<ParamSpec> specs = {{"p", {1}, 0, 1, true}};
  AdamWState s = make_adamw_state(1);
  float p = 1, g = 0.5f;
  adamw_step({0.1, 0.9, 0.999, 1e-8, 0.01}, s, &p, &g, specs);
  EXPECT_NEAR(p, 0.899000002, 1e-6);
  std::vector<float> gs = {3, 4};
  EXPECT_NEAR(clip_grad_norm(gs.data(), 2, 2.0), 5.0, 1e-12);
  EXPECT_NEAR(gs[0], 3 * 2 / (5 + 1e-6), 1e-6);
  EXPECT_NEAR(gs[1], 4 * 2 / (5 + 1e-6), 1e-6);
}

TEST(Scaler, FitsLikeStandardScaler) {
  const std::vector<float> x = {1, 5, 3, 5, 5, 5};  // 3 rows, 2 features; feature 1 constant
  const Scaler s = fit_scaler(x.data(), 3, 2);
  EXPECT_DOUBLE_EQ(s.mean[0], 3.0);
  EXPECT_NEAR(s.scale[0], std::sqrt(8.0 / 3.0), 1e-15);
  EXPECT_DOUBLE_EQ(s.mean[1], 5.0);
  EXPECT_DOUBLE_EQ(s.scale[1], 1.0);
}

}  // namespace
}  // namespace miso::nn
