// Evaluation: every method runs, MISO*'s guarantee holds on every instance (the evaluator asserts
// it and the report shows it), and a model trained at toy size beats the warm start in closed loop.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include "host/io/dataset.hpp"
#include "host/nn/trainer.hpp"
#include "miso/datagen.hpp"
#include "miso/error.hpp"
#include "miso/evaluate.hpp"
#include "miso/nn/model.hpp"

namespace miso {
namespace {

// Untrained models (random weights) in <dir>/<task>/: enough to exercise every method.
std::string random_models(const std::string& task, int K) {
  const std::string dir = ::testing::TempDir() + "/eval_models_" + task;
  ::mkdir(dir.c_str(), 0755);
  ::mkdir((dir + "/" + task).c_str(), 0755);
  nn::TransformerConfig c = nn::default_config(task, K);
  c.n_layer = 1;
  c.n_embd = 16;
  for (const std::string name : {"multi-output", "miso-pd", "miso-wta", "miso-mix"})
    nn::save_model(dir + "/" + task + "/" + name + ".safetensors", nn::make_model(task, c, nn::ModelKind::Transformer, 1, 3));
  c.K = 1;
  nn::save_model(dir + "/" + task + "/regression.safetensors", nn::make_model(task, c, nn::ModelKind::Transformer, 1, 4));
  nn::save_model(dir + "/" + task + "/ensemble.safetensors", nn::make_model(task, c, nn::ModelKind::Ensemble, K + 2, 5));
  return dir;
}

EvalOptions options(const std::string& task, Setting s, Mode m, const std::string& dir, int K) {
  EvalOptions o;
  o.task = task;
  o.setting = s;
  o.mode = m;
  o.methods = method_names();
  o.K = K;
  o.models_dir = dir;
  o.episodes = 3;
  o.steps = 8;
  o.online = online_preset(task, default_optimizer(task));
  o.oracle = oracle_preset(task, default_optimizer(task));
  o.progress = false;
  return o;
}

class EvalAll : public ::testing::TestWithParam<std::tuple<std::string, Setting, Mode>> {};

TEST_P(EvalAll, EveryMethodRunsAndMisoStarIsNeverWorseThanWarmStart) {
  const auto [task, setting, mode] = GetParam();
  const int K = 4;
  const auto rep = run_eval(options(task, setting, mode, random_models(task, K), K));
  ASSERT_EQ(rep.rows.size(), method_names().size());
  for (const auto& row : rep.rows) {
    EXPECT_TRUE(std::isfinite(row.mean)) << row.method;
    EXPECT_EQ(row.n, setting == Setting::OneOff ? 3 * 8 : 3) << row.method;
    double total = 0;
    for (double f : row.argmin_frequency) total += f;
    EXPECT_NEAR(total, 1.0, 1e-9) << row.method;
    if (row.method == "warm-start") EXPECT_EQ(row.share_not_worse_than_warm_start, 1.0);
    if (row.method.size() > 5 && row.method.substr(row.method.size() - 5) == "-star") {
      EXPECT_EQ(row.K, K + 1);
      // Multiple optimizers: the final cost is never worse than the warm start's on any instance.
      if (mode == Mode::Multiple) EXPECT_EQ(row.share_not_worse_than_warm_start, 1.0) << row.method;
    }
  }
}

std::string eval_name(const ::testing::TestParamInfo<EvalAll::ParamType>& i) {
  return std::get<0>(i.param) + (std::get<1>(i.param) == Setting::OneOff ? "_oneoff" : "_sequential") +
         (std::get<2>(i.param) == Mode::Single ? "_single" : "_multiple");
}
INSTANTIATE_TEST_SUITE_P(Tasks, EvalAll,
                         ::testing::Combine(::testing::Values("cartpole", "reacher", "driving"),
                                            ::testing::Values(Setting::OneOff, Setting::Sequential),
                                            ::testing::Values(Mode::Single, Mode::Multiple)),
                         eval_name);

TEST(Eval, BadRequestsNameTheProblem) {
  const std::string dir = random_models("cartpole", 4);
  auto o = options("cartpole", Setting::OneOff, Mode::Single, dir, 4);
  o.methods = {"miso-best"};
  EXPECT_THROW(run_eval(o), Error);
  o.methods = {"miso-wta"};
  o.K = 8;  // the file proposes 4
  try {
    run_eval(o);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("proposes 4 candidates but K = 8"), std::string::npos) << e.what();
  }
  o.models_dir = "/nonexistent";
  EXPECT_THROW(run_eval(o), Error);
}

// The end-to-end check at toy size: datagen -> train -> eval on cart-pole. MISO with winner-takes-all
// (plus the warm start, multiple optimizers) beats the warm start in the sequential setting.
TEST(EndToEnd, CartpoleMisoBeatsWarmStartInClosedLoop) {
  const std::string dir = ::testing::TempDir() + "/e2e";
  ::mkdir(dir.c_str(), 0755);
  ::mkdir((dir + "/cartpole").c_str(), 0755);
  DatagenOptions d = default_datagen_options("cartpole");
  d.seed_begin = 0;
  d.seed_end = 40;
  d.out = dir + "/data.safetensors";
  d.progress = false;
  ASSERT_TRUE(run_datagen(d));
  nn::TrainOptions t;
  t.task = "cartpole";
  t.config = nn::default_config("cartpole", 8);
  t.config.n_layer = 1;
  t.config.n_embd = 32;
  t.loss = nn::LossKind::Wta;
  t.weights = nn::default_loss_weights("cartpole", nn::LossKind::Wta);
  t.epochs = 6;
  t.batch = 64;
  t.lr = 1e-3;
  const auto trained = nn::train_model(io::load_dataset(d.out), t);
  nn::save_model(dir + "/cartpole/miso-wta.safetensors", trained.best);
  EvalOptions o = options("cartpole", Setting::Sequential, Mode::Multiple, dir, 8);
  o.methods = {"warm-start", "miso-wta", "miso-wta-star"};
  o.episodes = 20;
  o.steps = 0;
  const auto rep = run_eval(o);
  EXPECT_LT(rep.rows[1].mean, rep.rows[0].mean) << "MISO " << rep.rows[1].mean << " vs warm start " << rep.rows[0].mean;
  EXPECT_LT(rep.rows[2].mean, rep.rows[0].mean) << "MISO* " << rep.rows[2].mean << " vs warm start " << rep.rows[0].mean;
  std::printf("closed loop, 20 episodes: warm start %.4g, MISO-wta %.4g, MISO-wta* %.4g\n", rep.rows[0].mean,
              rep.rows[1].mean, rep.rows[2].mean);
}

}  // namespace
}  // namespace miso
