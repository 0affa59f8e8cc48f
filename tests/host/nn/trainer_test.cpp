// Training: the loss goes down on a small synthetic set; an interrupted run resumed from its
// checkpoint ends with the same bits as an uninterrupted one; AdamW matches torch's arithmetic.
#include "host/nn/trainer.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "host/io/safetensors.hpp"
#include "host/nn/adamw.hpp"
#include "host/nn/model_file.hpp"
#include "host/nn/scaler.hpp"
#include "common/synthetic_cartpole.hpp"
#include "miso/error.hpp"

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


// Issue #16.
std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}
std::string model_bytes(const Model& m, const std::string& name) {
  const std::string p = tmp_path(name);
  save_model(p, m);
  return slurp(p);
}

// The reproduction: 12 epochs, interrupted after 10 (the last checkpoint is epoch 9's), resumed.
TEST(Trainer, AResumedRunWritesTheUninterruptedBytesMetadataIncluded) {
  const io::Dataset d = synthetic_cartpole(60, 7);
  TrainOptions o = small_options();
  o.epochs = 12;
  o.val_every = 3;
  o.lr = 3e-2;  // noisy enough that the best validation comes before the last checkpoint
  o.checkpoint = tmp_path("meta_full.ckpt");
  const TrainResult full = train_model(d, o);
  TrainOptions a = o;
  a.checkpoint = tmp_path("meta_part.ckpt");
  a.stop_after_epochs = 10;
  ASSERT_FALSE(train_model(d, a).complete);
  TrainOptions b = a;
  b.stop_after_epochs = -1;
  b.resume = a.checkpoint;
  const TrainResult resumed = train_model(d, b);
  ASSERT_TRUE(resumed.complete);
  // The case of the issue: the best epoch comes before the checkpoint the run resumes from (epoch 9).
  const int best_epoch = nlohmann::json::parse(full.best.training_json).at("best_epoch").get<int>();
  EXPECT_LT(best_epoch, 9) << "the best epoch is not before the checkpoint: pick another seed or lr";
  EXPECT_EQ(full.best.training_json, resumed.best.training_json);
  EXPECT_EQ(model_bytes(full.best, "meta_full_best"), model_bytes(resumed.best, "meta_resumed_best"));
  EXPECT_EQ(model_bytes(full.last, "meta_full_last"), model_bytes(resumed.last, "meta_resumed_last"));
  EXPECT_EQ(slurp(o.checkpoint), slurp(a.checkpoint));
}

// A checkpoint whose model part is broken is refused on resume, naming what is wrong (train --resume
// copied a scaler of the wrong length into the model it wrote).
std::string resume_refusal(const io::Dataset& d, const TrainOptions& o, const std::string& ckpt,
                           const std::function<void(io::SafeTensors&)>& edit) {
  io::SafeTensors st = io::read_safetensors(ckpt);
  edit(st);
  const std::string bad = tmp_path("edited.ckpt");
  io::write_safetensors(bad, st);
  TrainOptions b = o;
  b.stop_after_epochs = -1;
  b.checkpoint = tmp_path("edited_out.ckpt");
  b.resume = bad;
  try {
    train_model(d, b);
  } catch (const Error& e) {
    return e.what();
  }
  return "resumed";
}

TEST(Trainer, ResumeRefusesABrokenCheckpoint) {
  const io::Dataset d = synthetic_cartpole(30, 8);
  TrainOptions o = small_options();
  o.epochs = 4;
  o.checkpoint = tmp_path("broken.ckpt");
  o.stop_after_epochs = 2;
  train_model(d, o);
  auto edit_json = [](const char* key, const std::function<void(nlohmann::json&)>& f) {
    return [key, f](io::SafeTensors& st) {
      nlohmann::json j = nlohmann::json::parse(st.metadata.at(key));
      f(j);
      st.metadata[key] = j.dump();
    };
  };
  std::string why = resume_refusal(d, o, o.checkpoint, edit_json("miso", [](nlohmann::json& j) {
    j["scalers"]["reference"]["mean"] = {0, 0, 0};
    j["scalers"]["reference"]["scale"] = {1, 1, 1};
  }));
  EXPECT_NE(why.find("scaler 'reference'"), std::string::npos) << why;
  EXPECT_NE(why.find("edited.ckpt"), std::string::npos) << why;  // the checkpoint is named
  why = resume_refusal(d, o, o.checkpoint, edit_json("miso", [](nlohmann::json& j) { j["scalers"]["input_trajectory"]["scale"] = {0}; }));
  EXPECT_NE(why.find("scaler 'input_trajectory'"), std::string::npos) << why;
  // 2^32 + 2 epochs read as 2 with get<int>().
  why = resume_refusal(d, o, o.checkpoint, edit_json("miso_train", [](nlohmann::json& j) { j["epochs_done"] = 4294967298ull; }));
  EXPECT_NE(why.find("epochs_done"), std::string::npos) << why;
  why = resume_refusal(d, o, o.checkpoint, edit_json("miso_train", [](nlohmann::json& j) { j["best_epoch"] = -3; }));
  EXPECT_NE(why.find("best_epoch"), std::string::npos) << why;
  why = resume_refusal(d, o, o.checkpoint, [](io::SafeTensors& st) {
    std::string& j = st.metadata.at("miso_train");
    j.insert(1, "\"epochs_done\":1,");
  });
  EXPECT_NE(why.find("\"epochs_done\" appears twice"), std::string::npos) << why;
  why = resume_refusal(d, o, o.checkpoint, [](io::SafeTensors& st) {
    for (auto& t : st.tensors)
      if (t.name.rfind("optim.v.", 0) == 0) {
        const float nan = std::nanf("");
        std::memcpy(t.bytes.data(), &nan, 4);
        break;
      }
  });
  EXPECT_NE(why.find("optim.v."), std::string::npos) << why;
  EXPECT_NE(why.find("finite"), std::string::npos) << why;
}

// A non-finite validation loss stops training with an error and leaves the last good checkpoint as
// it was (it was accepted: the epoch's "best" comparison simply failed, and the checkpoint moved on).
TEST(Trainer, ANonFiniteValidationLossStopsAndKeepsTheLastGoodCheckpoint) {
  const io::Dataset clean = synthetic_cartpole(20, 9);
  TrainOptions o = small_options();
  o.epochs = 1;
  // An oracle control of 3e38 squares to inf in float: poisoned in the validation split, only the
  // validation loss is non-finite. Which instances are validation ones is the trainer's seeded split.
  auto poisoned = [&](int i) {
    io::Dataset d = clean;
    d.input_trajectory[static_cast<size_t>(i) * d.H] = 3e38f;
    return d;
  };
  int val_instance = -1;
  std::string why;
  for (int i = 0; i < clean.n && val_instance < 0; ++i) {
    try {
      train_model(poisoned(i), o);
    } catch (const Error& e) {
      if (std::string(e.what()).find("validation") != std::string::npos) { val_instance = i; why = e.what(); }
    }
  }
  ASSERT_GE(val_instance, 0) << "no instance made training stop on its validation loss";
  EXPECT_NE(why.find("epoch 1"), std::string::npos) << why;

  // Interrupted after a good validation (epoch 2), resumed on data whose validation loss is inf at epoch 4.
  TrainOptions a = small_options();
  a.epochs = 4;
  a.val_every = 2;
  a.checkpoint = tmp_path("nan_val.ckpt");
  a.stop_after_epochs = 2;
  train_model(clean, a);
  const std::string good = slurp(a.checkpoint);
  ASSERT_FALSE(good.empty());
  TrainOptions b = a;
  b.stop_after_epochs = -1;
  b.resume = a.checkpoint;
  try {
    train_model(poisoned(val_instance), b);
    ADD_FAILURE() << "a non-finite validation loss was accepted";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("validation loss"), std::string::npos) << msg;
    EXPECT_NE(msg.find("epoch 4"), std::string::npos) << msg;
    EXPECT_NE(msg.find(a.checkpoint), std::string::npos) << msg;
  }
  EXPECT_EQ(slurp(a.checkpoint), good);
}

}  // namespace
}  // namespace miso::nn
