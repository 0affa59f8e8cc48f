// Model files: save -> load is bit-exact (weights, scalers, settings); broken files are refused.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "common/bounded.hpp"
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


// Issue #16: content checks at load.

// load_model's error for st, run in a child capped at 1 GB of address space ("returned" if it loads).
std::string load_refusal(const io::SafeTensors& st, const std::string& name) {
  const std::string p = tmp_path(name + ".safetensors");
  io::write_safetensors(p, st);
  return test::run_with_memory_cap([&] { load_model(p); });
}

// good with the "miso" metadata JSON changed by edit.
io::SafeTensors with_meta(const io::SafeTensors& good, const std::function<void(nlohmann::json&)>& edit) {
  io::SafeTensors st = good;
  nlohmann::json j = nlohmann::json::parse(st.metadata["miso"]);
  edit(j);
  st.metadata["miso"] = j.dump();
  return st;
}

void expect_error_naming(const std::string& what, const std::string& needle) {
  EXPECT_EQ(what.rfind("error: ", 0), 0u) << what;
  EXPECT_NE(what.find(needle), std::string::npos) << "expected '" << needle << "' in: " << what;
}

TEST(ModelFile, SizesInTheMetadataAreCheckedAgainstTheTensorsPresentBeforeAllocating) {
  io::SafeTensors good;
  model_to_safetensors(sample_model(ModelKind::Transformer), good);  // 2 layers, width 16: ~17 KB
  EXPECT_EQ(load_refusal(good, "sizes_ok"), "returned");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) { j["config"]["n_layer"] = 2147483647; }), "layers"), "n_layer");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) { j["config"]["n_embd"] = 8192; }), "width"), "n_embd");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) { j["config"]["n_embd"] = 1 << 30; }), "width2"), "n_embd");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) { j["config"]["K"] = 1 << 28; j["K"] = 1 << 28; }), "K"), "K");
  io::SafeTensors ens;
  model_to_safetensors(sample_model(ModelKind::Ensemble), ens);
  EXPECT_EQ(load_refusal(ens, "ens_ok"), "returned");
  expect_error_naming(load_refusal(with_meta(ens, [](auto& j) { j["members"] = 100000000; j["K"] = 100000000; }), "members"),
                      "members");
  // A reference state_dict (flat string metadata) is held to the same.
  io::SafeTensors flat = good;
  flat.metadata.erase("miso");
  EXPECT_EQ(load_refusal(flat, "flat_ok"), "returned");
  flat.metadata["n_layer"] = "2147483647";
  expect_error_naming(load_refusal(flat, "flat_layers"), "n_layer");
}

// The forward's output is [B][src_len][K][out_dim] and predict_candidates reads it as [B][H][K][NU]:
// a toy model (whose network is exempt from src_dim = NX + NU) with out_dim 2 loaded and then wrote
// past predict_candidates' buffer (fuzz find: tests/fuzz/regressions/model/toy-out-dim-overflows-predict).
TEST(ModelFile, TheToysNetworkMustFitItsHorizonAndControls) {
  const TransformerConfig c = default_config("toy", 1);
  io::SafeTensors good;
  model_to_safetensors(make_model("toy", c, ModelKind::Transformer, 1, 7), good);
  EXPECT_EQ(load_refusal(good, "toy_ok"), "returned");
  TransformerConfig wide = c;
  wide.out_dim = 2;
  io::SafeTensors bad;
  model_to_safetensors(make_model("toy", wide, ModelKind::Transformer, 1, 7), bad);
  expect_error_naming(load_refusal(bad, "toy_out_dim"), "out_dim");
  TransformerConfig longer = c;
  longer.src_len = c.src_len + 1;
  io::SafeTensors bad_len;
  model_to_safetensors(make_model("toy", longer, ModelKind::Transformer, 1, 7), bad_len);
  expect_error_naming(load_refusal(bad_len, "toy_src_len"), "src_len");
}

TEST(ModelFile, IntegersInTheMetadataAreReadWholeNotTruncated) {
  io::SafeTensors good;
  model_to_safetensors(sample_model(ModelKind::Transformer), good);
  // 2^32 + 2 read as 2 (the real layer count) with get<int>().
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) { j["config"]["n_layer"] = 4294967298ull; }), "trunc"), "n_layer");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) { j["config"]["n_head"] = 2.5; }), "float"), "n_head");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) { j["version"] = 4294967297ull; }), "version"), "version");
  io::SafeTensors flat = good;
  flat.metadata.erase("miso");
  flat.metadata["n_layer"] = "4294967298";  // std::stoi threw std::out_of_range, not a miso::Error
  expect_error_naming(load_refusal(flat, "flat_trunc"), "n_layer");
  flat.metadata["n_layer"] = "2 layers";  // std::stoi read 2
  expect_error_naming(load_refusal(flat, "flat_text"), "n_layer");
}

TEST(ModelFile, NonFiniteWeightsAreRefusedNamingTheTensor) {
  io::SafeTensors good;
  model_to_safetensors(sample_model(ModelKind::Transformer), good);
  for (const float bad : {std::nanf(""), INFINITY, -INFINITY}) {
    io::SafeTensors st = good;
    for (auto& t : st.tensors)
      if (t.name == "transformer.h.1.attn.c_proj.weight") std::memcpy(t.bytes.data() + 4 * 7, &bad, 4);
    expect_error_naming(load_refusal(st, "nan"), "transformer.h.1.attn.c_proj.weight");
  }
}

TEST(ModelFile, ScalersMustFitTheTaskWithPositiveScales) {
  io::SafeTensors good;
  model_to_safetensors(sample_model(ModelKind::Transformer), good);
  // cart-pole: nx 4, nu 1. predict read past a 3-long reference scaler.
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) {
                        j["scalers"]["reference"] = {{"mean", {0, 0, 0}}, {"scale", {1, 1, 1}}};
                      }), "short"), "reference");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) {
                        j["scalers"]["input_trajectory"] = {{"mean", {0, 0}}, {"scale", {1, 1}}};
                      }), "long"), "input_trajectory");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) {
                        j["scalers"]["warm_start_state_trajectory"] = {{"mean", {0, 0, 0, 0}}, {"scale", {1, 0, 1, 1}}};
                      }), "zero"), "warm_start_state_trajectory");
  expect_error_naming(load_refusal(with_meta(good, [](auto& j) {
                        j["scalers"]["input_trajectory"] = {{"mean", {0}}, {"scale", {-2}}};
                      }), "negative"), "input_trajectory");
  // A non-finite mean is written as null (nlohmann's dump of NaN and inf).
  Model inf = sample_model(ModelKind::Transformer);
  inf.scalers.current_state = {{0, INFINITY, 0, 0}, {1, 1, 1, 1}};
  io::SafeTensors st;
  model_to_safetensors(inf, st);
  expect_error_naming(load_refusal(st, "inf"), "scaler 'current_state' mean[1]");
}

TEST(ModelFile, AMetadataKeyGivenTwiceIsRefused) {
  io::SafeTensors st;
  model_to_safetensors(sample_model(ModelKind::Transformer), st);
  std::string& j = st.metadata["miso"];
  const auto pos = j.find("\"n_layer\":2");
  ASSERT_NE(pos, std::string::npos);
  j.insert(pos, "\"n_layer\":1,");  // nlohmann kept the last, silently
  expect_error_naming(load_refusal(st, "dup"), "\"n_layer\" appears twice");
}

}  // namespace
}  // namespace miso::nn
