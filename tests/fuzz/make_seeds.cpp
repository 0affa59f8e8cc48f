// miso_fuzz_seeds DIR: writes the generated part of the seed corpora into DIR/<target>/ (the rest
// comes from the bundled models and the `miso` tool: tests/fuzz/make_corpus.sh). Small on purpose:
// a fuzzer mutates small inputs faster, and each seed covers one shape of valid file.
//   checkpoint/  training checkpoints of both runs of entries.hpp (selector byte + file): after the
//                first epoch and complete
//   model/       tiny models (1 layer, width 4): Transformer K = 2, ensemble of 2, a reference-style
//                state_dict (flat string metadata, no "miso" key), the toy's §10 model
//   safetensors/ every dtype, an empty and a 0-d tensor, metadata; and the tiny Transformer
//   dataset/     the checkpoint target's dataset, with episode and step
//   problems/    cart-pole and driving problems with candidates and a warm start
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include <unistd.h>

#include "entries.hpp"
#include "host/io/safetensors.hpp"
#include "host/nn/model_file.hpp"
#include "host/nn/scaler.hpp"
#include "miso/error.hpp"
#include "miso/problem_file.hpp"
#include "miso/sampling.hpp"
#include "miso/task_registry.hpp"

namespace fs = std::filesystem;
using namespace miso;

namespace {

fs::path g_dir;

void write_bytes(const std::string& target, const std::string& name, const std::vector<uint8_t>& bytes) {
  fs::create_directories(g_dir / target);
  const fs::path p = g_dir / target / name;
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  MISO_CHECK(out.good(), "cannot write '", p.string(), "'");
  std::printf("%s (%zu bytes)\n", p.string().c_str(), bytes.size());
}

std::vector<uint8_t> file_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::vector<uint8_t> model_bytes(const nn::Model& m, bool reference_style = false) {
  io::SafeTensors st;
  nn::model_to_safetensors(m, st);
  if (reference_style) st.metadata.erase("miso");
  return io::serialize_safetensors(st);
}

nn::Model tiny_model(nn::ModelKind kind, int K, int members) {
  nn::TransformerConfig c = nn::default_config("cartpole", K);
  c.n_layer = 1;
  c.n_head = 2;
  c.n_embd = 4;
  nn::Model m = nn::make_model("cartpole", c, kind, members, 3);
  const io::Dataset& d = fuzz::checkpoint_dataset();
  std::vector<int64_t> all;
  for (int64_t i = 0; i < d.n; ++i) all.push_back(i);
  m.scalers = nn::fit_scalers(d, all);
  m.loss = K > 1 ? nn::LossKind::Wta : nn::LossKind::None;
  m.weights = nn::default_loss_weights("cartpole", m.loss);
  return m;
}

void checkpoints() {
  const fs::path tmp = fs::temp_directory_path() / ("miso_fuzz_seeds." + std::to_string(::getpid()));
  fs::create_directories(tmp);
  for (int run = 0; run < fuzz::kCheckpointRuns; ++run) {
    for (int stop : {1, -1}) {
      nn::TrainOptions o = fuzz::checkpoint_options(run);
      o.checkpoint = (tmp / "ck.safetensors").string();
      o.stop_after_epochs = stop;
      nn::train_model(fuzz::checkpoint_dataset(), o);
      std::vector<uint8_t> b = file_bytes(o.checkpoint);
      b.insert(b.begin(), static_cast<uint8_t>(run));
      write_bytes("checkpoint", std::string(run == 0 ? "transformer" : "ensemble") + (stop == 1 ? "-epoch1" : "-complete"), b);
    }
  }
  fs::remove_all(tmp);
}

void models() {
  const nn::Model t = tiny_model(nn::ModelKind::Transformer, 2, 1);
  write_bytes("model", "tiny-transformer.safetensors", model_bytes(t));
  write_bytes("model", "tiny-ensemble.safetensors", model_bytes(tiny_model(nn::ModelKind::Ensemble, 1, 2)));
  write_bytes("model", "tiny-statedict.safetensors", model_bytes(t, true));
  write_bytes("model", "toy.safetensors",
              model_bytes(nn::make_model("toy", nn::default_config("toy", 2), nn::ModelKind::Transformer, 1, 1)));
  write_bytes("safetensors", "tiny-transformer.safetensors", model_bytes(t));
}

void safetensors() {
  io::SafeTensors st;
  const float f[6] = {1, -2, 3.5f, 0, 1e-30f, 7};
  const double d[3] = {1e300, -0.0, 2};
  const int64_t l[2] = {-1, 1LL << 40};
  const int32_t i[4] = {1, 2, 3, -4};
  const uint8_t u[5] = {0, 1, 2, 254, 255};
  st.add_f32("f32", {2, 3}, f);
  st.add_f64("f64", {3}, d);
  st.add_i64("i64", {2, 1}, l);
  st.add("i32", io::Dtype::I32, {2, 2}, i);
  st.add("u8", io::Dtype::U8, {5}, u);
  st.add_f32("empty", {0, 4}, nullptr);
  st.add_f32("scalar", {}, f);
  st.metadata = {{"format", "x"}, {"note", "every dtype"}};
  write_bytes("safetensors", "dtypes.safetensors", io::serialize_safetensors(st));
}

void dataset() {
  io::Dataset d = fuzz::checkpoint_dataset();
  d.episode.resize(d.n);
  d.step.resize(d.n);
  for (int64_t i = 0; i < d.n; ++i) {
    d.episode[i] = i / 4;
    d.step[i] = i % 4;
  }
  const fs::path p = g_dir / "dataset" / "checkpoint-dataset.safetensors";
  fs::create_directories(p.parent_path());
  io::save_dataset(p.string(), d);
  std::printf("%s (%ju bytes)\n", p.string().c_str(), static_cast<uintmax_t>(fs::file_size(p)));
}

void problems() {
  for (const char* task : {"cartpole", "driving"}) {
    const ProblemBatch<double> pb = sample_problems<double>(task, std::string(task) == "driving" ? 1 : 2, 5);
    const TaskShape ts = task_shape(task);
    nlohmann::json doc = problems_to_json(pb);
    for (auto& p : doc["problems"]) {
      nlohmann::json cands = nlohmann::json::array();
      for (int k = 0; k < 2; ++k) {
        nlohmann::json seq = nlohmann::json::array();
        for (int t = 0; t < ts.horizon; ++t) seq.push_back(std::vector<double>(ts.nu, 0.25 * (k + 1)));
        cands.push_back(seq);
      }
      p["candidates"] = cands;
      nlohmann::json u = nlohmann::json::array(), x = nlohmann::json::array();
      for (int t = 0; t < ts.horizon; ++t) u.push_back(std::vector<double>(ts.nu, 0.1));
      for (int t = 0; t <= ts.horizon; ++t) x.push_back(p["state"]);
      p["warm_start"] = {{"controls", u}, {"states", x}};
    }
    const std::string text = doc.dump();
    write_bytes("problems", std::string(task) + "-candidates-warm-start.json", std::vector<uint8_t>(text.begin(), text.end()));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: miso_fuzz_seeds DIR   (writes DIR/<target>/<seed>)\n");
    return 2;
  }
  g_dir = argv[1];
  try {
    checkpoints();
    models();
    safetensors();
    dataset();
    problems();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "miso_fuzz_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
