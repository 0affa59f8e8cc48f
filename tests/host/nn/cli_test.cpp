// The `miso train`, `miso predict` and `miso toy` commands end to end, run as the built binary:
// exit codes, the files they write, and resume after an interruption giving the same file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "miso/nn/model.hpp"

namespace {

std::string tmp(const std::string& name) { return ::testing::TempDir() + "/cli_" + std::to_string(::getpid()) + "_" + name; }
int run(const std::string& args, const std::string& env = "") {
  return std::system((env + " " + std::string(MISO_BIN) + " " + args + " > /dev/null 2>&1").c_str());
}
std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}

TEST(Cli, ToyTrainPredictAndResume) {
  const std::string data = tmp("toy.safetensors"), json_out = tmp("toy.json");
  ASSERT_EQ(run("toy --seeds 0 --epochs 300 --json " + json_out + " --data-out " + data), 0);
  const auto doc = nlohmann::json::parse(slurp(json_out));
  EXPECT_EQ(doc["optima"], nlohmann::json({-1.5, 2.0}));
  for (const char* v : {"ensemble", "pd", "wta", "mix"}) EXPECT_EQ(doc["variants"][v].size(), 2u) << v;

  const std::string common = "train --task toy --data " + data + " --K 2 --loss wta --batch 2 --epochs 9 --val-every 3 --quiet";
  ASSERT_EQ(run(common + " --out " + tmp("full.safetensors")), 0);
  ASSERT_EQ(run(common + " --out " + tmp("part.safetensors") + " --stop-after-epochs 5"), 0);
  ASSERT_EQ(run(common + " --out " + tmp("part.safetensors") + " --resume " + tmp("part.ckpt.safetensors")), 0);
  ASSERT_FALSE(slurp(tmp("part.safetensors")).empty());
  ASSERT_FALSE(slurp(tmp("part.ckpt.safetensors")).empty());
  EXPECT_EQ(slurp(tmp("full.safetensors")), slurp(tmp("part.safetensors")));
  EXPECT_EQ(slurp(tmp("full.ckpt.safetensors")), slurp(tmp("part.ckpt.safetensors")));
  const miso::nn::Model m = miso::nn::load_model(tmp("full.safetensors"));
  EXPECT_EQ(m.candidates(), 2);
  EXPECT_EQ(m.loss, miso::nn::LossKind::Wta);

  const std::string probs = tmp("problems.json"), pred = tmp("pred.json");
  std::ofstream(probs) << R"({"task": "toy", "problems": [{"state": [0], "goal": [0]}, {"state": [0.5], "goal": [0]}]})";
  ASSERT_EQ(run("predict --model " + tmp("full.safetensors") + " --problems " + probs + " --out " + pred), 0);
  const auto p = nlohmann::json::parse(slurp(pred));
  ASSERT_EQ(p["problems"].size(), 2u);
  EXPECT_EQ(p["problems"][1]["candidates"].size(), 2u);     // K
  EXPECT_EQ(p["problems"][1]["candidates"][0].size(), 5u);  // H
  // Errors exit with 2 and write nothing.
  EXPECT_EQ(WEXITSTATUS(run("predict --model " + data + " --problems " + probs + " --out " + tmp("bad.json"))), 2);
  EXPECT_EQ(WEXITSTATUS(run("train --task cartpole --data " + data + " --out " + tmp("bad.safetensors"))), 2);
  EXPECT_EQ(WEXITSTATUS(run("train --task toy --data " + data + " --out " + tmp("bad.safetensors") + " --backend tpu")), 2);
  EXPECT_FALSE(std::ifstream(tmp("bad.safetensors")).good());
  EXPECT_FALSE(std::ifstream(tmp("bad.json")).good());

  // The CPU kernel set (host/nn/cpu_kernels.hpp): an unknown MISO_CPU_KERNELS is refused before
  // anything is written; the generic set predicts what the default does within the sets' tolerance.
  const std::string predict = "predict --model " + tmp("full.safetensors") + " --problems " + probs + " --out ";
  EXPECT_EQ(WEXITSTATUS(run(predict + tmp("bad.json"), "MISO_CPU_KERNELS=sse9")), 2);
  EXPECT_FALSE(std::ifstream(tmp("bad.json")).good());
  ASSERT_EQ(run(predict + tmp("pred_generic.json"), "MISO_CPU_KERNELS=generic"), 0);
  const auto g = nlohmann::json::parse(slurp(tmp("pred_generic.json")));
  for (size_t i = 0; i < 2; ++i)
    for (size_t k = 0; k < 2; ++k)
      for (size_t h = 0; h < 5; ++h) {
        const double a = p["problems"][i]["candidates"][k][h][0], b = g["problems"][i]["candidates"][k][h][0];
        EXPECT_NEAR(a, b, 1e-4 * (1 + std::abs(b))) << "problem " << i << " candidate " << k << " step " << h;
      }
}

}  // namespace
