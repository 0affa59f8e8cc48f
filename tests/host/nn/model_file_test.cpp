// Model files: save -> load is bit-exact (weights, scalers, settings); broken files are refused.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <fstream>

#include "common/fixtures.hpp"
#include "host/io/safetensors.hpp"
#include "host/nn/model_file.hpp"
#include "host/nn/transformer.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"

namespace miso::nn {
namespace {

std::string tmp_path(const std::string& name) { return ::testing::TempDir() + "/mf_" + std::to_string(::getpid()) + "_" + name; }

Model sample_model(ModelKind kind) {
  TransformerConfig c = default_config("cartpole", kind == ModelKind::Ensemble ? 1 : 3);
  c.n_layer = 2;
  c.n_embd = 16;
  Model m = make_model("cartpole", c, kind, kind == ModelKind::Ensemble ? 3 : 1, 42);
  m.loss = LossKind::Mix;
  m.weights = default_loss_weights("cartpole", LossKind::Mix);
  m.scalers.reference = {{0.1, -2.0 / 3.0, 1e-17, 5}, {1, 0.3, 1.0 / 7.0, 2}};
  m.scalers.input_trajectory = {{0.25}, {3.0 / 11.0}};
  m.training_json = R"({"epochs":3,"lr":0.0003})";
  return m;
}

void expect_same(const Model& a, const Model& b) {
  EXPECT_EQ(a.kind, b.kind);
  EXPECT_EQ(a.task, b.task);
  EXPECT_EQ(a.config.n_layer, b.config.n_layer);
  EXPECT_EQ(a.config.n_embd, b.config.n_embd);
  EXPECT_EQ(a.config.K, b.config.K);
  EXPECT_EQ(a.config.dropout, b.config.dropout);
  ASSERT_EQ(a.members.size(), b.members.size());
  for (size_t m = 0; m < a.members.size(); ++m) {
    ASSERT_EQ(a.members[m].size(), b.members[m].size());
    EXPECT_EQ(0, std::memcmp(a.members[m].data(), b.members[m].data(), a.members[m].size() * sizeof(float)));
  }
  EXPECT_EQ(a.scalers.reference.mean, b.scalers.reference.mean);
  EXPECT_EQ(a.scalers.reference.scale, b.scalers.reference.scale);
  EXPECT_EQ(a.scalers.input_trajectory.scale, b.scalers.input_trajectory.scale);
  EXPECT_EQ(a.loss, b.loss);
  EXPECT_EQ(a.weights.pd, b.weights.pd);
  EXPECT_EQ(a.weights.state, b.weights.state);
}

TEST(ModelFile, SaveLoadRoundTripsBitExactly) {
  for (ModelKind kind : {ModelKind::Transformer, ModelKind::Ensemble}) {
    const Model m = sample_model(kind);
    const std::string p = tmp_path("m.safetensors");
    save_model(p, m);
    const Model back = load_model(p);
    expect_same(m, back);
    EXPECT_EQ(back.candidates(), 3);
    // Saving again gives the identical file.
    const std::string p2 = tmp_path("m2.safetensors");
    save_model(p2, back);
    std::ifstream f1(p, std::ios::binary), f2(p2, std::ios::binary);
    std::string s1((std::istreambuf_iterator<char>(f1)), {}), s2((std::istreambuf_iterator<char>(f2)), {});
    EXPECT_EQ(s1, s2);
  }
}

TEST(ModelFile, TensorNamesAreTheReferenceStateDict) {
  const Model m = sample_model(ModelKind::Transformer);
  io::SafeTensors st;
  model_to_safetensors(m, st);
  EXPECT_TRUE(st.has("transformer.src_enc.weight"));
  EXPECT_TRUE(st.has("transformer.h.1.mlp.c_proj.weight"));
  EXPECT_TRUE(st.has("transformer.ln_f.weight"));
  EXPECT_TRUE(st.has("dec.bias"));
  EXPECT_EQ(st.get("dec.weight").shape, (std::vector<int64_t>{3, 16}));
  // The fixture loads as it is; ln_f is kept.
  const Model f = load_model(test::fixture_path("transformer_cartpole_K4.safetensors"));
  const auto fst = io::read_safetensors(test::fixture_path("transformer_cartpole_K4.safetensors"));
  const auto lnf = fst.f32("transformer.ln_f.weight");
  const auto W = carve_tensors<const float*>(f.config, f.members[0].data());
  EXPECT_EQ(0, std::memcmp(W.lnf_w, lnf.data(), lnf.size() * sizeof(float)));
}

void expect_refused(const io::SafeTensors& st, const std::string& needle) {
  const std::string p = tmp_path("bad.safetensors");
  io::write_safetensors(p, st);
  try {
    load_model(p);
    ADD_FAILURE() << "accepted a file that should be refused (" << needle << ")";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(ModelFile, RefusesWrongNamesShapesDtypesAndTruncation) {
  const Model m = sample_model(ModelKind::Transformer);
  io::SafeTensors good;
  model_to_safetensors(m, good);
  {  // missing tensor
    io::SafeTensors st = good;
    st.tensors.erase(st.tensors.begin() + 4);
    expect_refused(st, good.tensors[4].name);
  }
  {  // renamed tensor
    io::SafeTensors st = good;
    st.tensors[2].name = "transformer.time_emb.weight";
    expect_refused(st, "transformer.time_emb.emb.weight");
  }
  {  // extra tensor
    io::SafeTensors st = good;
    const float z = 0;
    st.add_f32("transformer.h.9.ln_1.weight", {1}, &z);
    expect_refused(st, "transformer.h.9.ln_1.weight");
  }
  {  // wrong shape
    io::SafeTensors st = good;
    for (auto& t : st.tensors)
      if (t.name == "dec.weight") t.shape = {16, 3};
    expect_refused(st, "dec.weight");
  }
  {  // wrong dtype
    io::SafeTensors st;
    st.metadata = good.metadata;
    for (const auto& t : good.tensors) {
      if (t.name == "dec.bias") {
        const double d[3] = {0, 0, 0};
        st.add_f64(t.name, t.shape, d);
      } else {
        st.tensors.push_back(t);
      }
    }
    expect_refused(st, "dec.bias");
  }
  {  // inconsistent metadata: a config that does not fit the task
    io::SafeTensors st = good;
    auto j = st.metadata["miso"];
    const auto pos = j.find("\"src_len\":9");
    ASSERT_NE(pos, std::string::npos);
    j.replace(pos, 11, "\"src_len\":8");
    st.metadata["miso"] = j;
    expect_refused(st, "src_len");
  }
  {  // unsupported version
    io::SafeTensors st = good;
    auto j = st.metadata["miso"];
    const auto pos = j.find("\"version\":1");
    ASSERT_NE(pos, std::string::npos);
    j.replace(pos, 11, "\"version\":9");
    st.metadata["miso"] = j;
    expect_refused(st, "version");
  }
  {  // truncated and corrupt files
    const auto bytes = io::serialize_safetensors(good);
    const std::string p = tmp_path("trunc.safetensors");
    for (size_t cut : {bytes.size() / 2, bytes.size() - 1}) {
      std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(cut));
      EXPECT_THROW(load_model(p), Error);
    }
    auto corrupt = bytes;
    corrupt[12] = '#';
    std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(corrupt.data()), static_cast<std::streamsize>(corrupt.size()));
    EXPECT_THROW(load_model(p), Error);
  }
}

}  // namespace
}  // namespace miso::nn
