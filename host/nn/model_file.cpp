// Model construction, files and raw evaluation; see miso/nn/model.hpp and model_file.hpp.
#include "host/nn/model_file.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "host/nn/transformer.hpp"
#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::nn {

using nlohmann::json;

const char* loss_kind_name(LossKind k) {
  switch (k) {
    case LossKind::None: return "none";
    case LossKind::Pd: return "pd";
    case LossKind::Wta: return "wta";
    case LossKind::Mix: return "mix";
  }
  return "?";
}

LossKind parse_loss_kind(const std::string& s) {
  if (s == "none") return LossKind::None;
  if (s == "pd") return LossKind::Pd;
  if (s == "wta") return LossKind::Wta;
  if (s == "mix") return LossKind::Mix;
  throw Error("unknown loss '" + s + "' (expected none, pd, wta or mix)");
}

LossWeights default_loss_weights(const std::string& task, LossKind kind) {
  LossWeights w;
  const TaskTraits& t = find_task(task).traits;
  w.ctrl = t.loss_ctrl;
  w.state = t.loss_state;
  w.pd_scale = t.loss_pd_scale;
  const double pd = kind == LossKind::Mix && t.loss_pd_mix >= 0 ? t.loss_pd_mix : t.loss_pd;
  w.pd = (kind == LossKind::Pd || kind == LossKind::Mix) ? pd : 0.0;
  return w;
}

Model make_model(const std::string& task, const TransformerConfig& config, ModelKind kind, int members, uint64_t seed) {
  check_config(config);
  task_shape(task);
  MISO_CHECK(members >= 1, "make_model: need at least one member");
  MISO_CHECK(kind == ModelKind::Ensemble || members == 1, "make_model: a plain Transformer has one member");
  Model m;
  m.kind = kind;
  m.task = task;
  m.config = config;
  m.members.resize(members);
  for (int i = 0; i < members; ++i) {
    m.members[i].resize(param_count(config));
    init_params(config, m.members[i].data(), seed + static_cast<uint64_t>(i));
  }
  return m;
}

void model_forward(const Model& model, const float* src, int B, float* out) {
  const TransformerConfig& c = model.config;
  const int T = c.src_len, KD = c.K * c.out_dim, M = static_cast<int>(model.members.size());
  // Ensembles: one member per thread (each member's own layers then run serially).
#pragma omp parallel for schedule(static) if (M > 1)
  for (int m = 0; m < M; ++m) {
    TransformerContext<float> ctx;
    std::vector<float> part(static_cast<size_t>(B) * T * KD);
    transformer_forward(c, model.members[m].data(), src, B, part.data(), ctx);
    for (int bt = 0; bt < B * T; ++bt)
      std::copy(part.begin() + static_cast<std::ptrdiff_t>(bt) * KD, part.begin() + static_cast<std::ptrdiff_t>(bt + 1) * KD,
                out + (static_cast<size_t>(bt) * M + m) * KD);
  }
}

namespace {
json scaler_json(const Scaler& s) { return {{"mean", s.mean}, {"scale", s.scale}}; }
Scaler scaler_from(const json& j, const char* name) {
  MISO_CHECK(j.contains(name) && j[name].contains("mean") && j[name].contains("scale"), "model metadata: scaler '", name, "' is missing");
  Scaler s{j[name]["mean"].get<std::vector<double>>(), j[name]["scale"].get<std::vector<double>>()};
  MISO_CHECK(s.mean.size() == s.scale.size(), "model metadata: scaler '", name, "' mean and scale differ in size");
  return s;
}
#define MISO_SCALER_FIELDS(X) X(current_state) X(reference) X(input_trajectory) X(state_trajectory) \
  X(warm_start_input_trajectory) X(warm_start_state_trajectory)
}  // namespace

std::string scalers_to_json(const Scalers& s) {
  json j;
#define MISO_X(f) j[#f] = scaler_json(s.f);
  MISO_SCALER_FIELDS(MISO_X)
#undef MISO_X
  return j.dump();
}

Scalers scalers_from_json(const std::string& text) {
  const json j = json::parse(text);
  Scalers s;
#define MISO_X(f) s.f = scaler_from(j, #f);
  MISO_SCALER_FIELDS(MISO_X)
#undef MISO_X
  return s;
}

std::string member_prefix(const Model& model, int m) {
  return model.kind == ModelKind::Ensemble ? "members." + std::to_string(m) + "." : std::string();
}

void model_to_safetensors(const Model& model, io::SafeTensors& st) {
  const auto specs = param_layout(model.config);
  for (int m = 0; m < static_cast<int>(model.members.size()); ++m) {
    MISO_CHECK(model.members[m].size() == static_cast<size_t>(param_count(model.config)), "save_model: member ", m, " holds ",
               model.members[m].size(), " parameters, the configuration needs ", param_count(model.config));
    for (const auto& p : specs) st.add_f32(member_prefix(model, m) + p.name, p.shape, model.members[m].data() + p.offset);
  }
  const TransformerConfig& c = model.config;
  json meta = {
      {"format", "miso-model"},
      {"version", kModelFormatVersion},
      {"kind", model.kind == ModelKind::Ensemble ? "ensemble" : "transformer"},
      {"members", model.members.size()},
      {"task", model.task},
      {"K", model.candidates()},
      {"config", {{"n_layer", c.n_layer}, {"n_head", c.n_head}, {"n_embd", c.n_embd}, {"dropout", c.dropout},
                  {"src_dim", c.src_dim}, {"src_len", c.src_len}, {"out_dim", c.out_dim}, {"K", c.K},
                  {"output_tanh", c.output_tanh}}},
      {"loss", {{"kind", loss_kind_name(model.loss)}, {"ctrl", model.weights.ctrl}, {"state", model.weights.state},
                {"pd", model.weights.pd}, {"pd_scale", model.weights.pd_scale}}},
      {"scalers", json::parse(scalers_to_json(model.scalers))},
      {"training", json::parse(model.training_json)},
  };
  st.metadata["miso"] = meta.dump();
  // The reference's flat keys, so the file reads like the reference fixtures.
  st.metadata["format"] = "miso-model";
  st.metadata["task"] = model.task;
  st.metadata["K"] = std::to_string(c.K);
  st.metadata["n_layer"] = std::to_string(c.n_layer);
  st.metadata["n_head"] = std::to_string(c.n_head);
  st.metadata["n_embd"] = std::to_string(c.n_embd);
  st.metadata["src_dim"] = std::to_string(c.src_dim);
  st.metadata["src_len"] = std::to_string(c.src_len);
  st.metadata["out_dim"] = std::to_string(c.out_dim);
}

Model model_from_safetensors(const io::SafeTensors& st, const std::string& what, const std::vector<std::string>& extra) {
  Model m;
  int members = 1;
  try {
    auto it = st.metadata.find("miso");
    if (it != st.metadata.end()) {
      const json j = json::parse(it->second);
      MISO_CHECK(j.value("format", "") == "miso-model", "metadata format is not 'miso-model'");
      const int version = j.at("version").get<int>();
      MISO_CHECK(version == kModelFormatVersion, "unsupported model format version ", version, " (this build reads ",
                 kModelFormatVersion, ")");
      const std::string kind = j.at("kind").get<std::string>();
      MISO_CHECK(kind == "transformer" || kind == "ensemble", "unknown model kind '", kind, "'");
      m.kind = kind == "ensemble" ? ModelKind::Ensemble : ModelKind::Transformer;
      members = j.at("members").get<int>();
      m.task = j.at("task").get<std::string>();
      const json& c = j.at("config");
      m.config.n_layer = c.at("n_layer").get<int>();
      m.config.n_head = c.at("n_head").get<int>();
      m.config.n_embd = c.at("n_embd").get<int>();
      m.config.dropout = c.at("dropout").get<double>();
      m.config.src_dim = c.at("src_dim").get<int>();
      m.config.src_len = c.at("src_len").get<int>();
      m.config.out_dim = c.at("out_dim").get<int>();
      m.config.K = c.at("K").get<int>();
      m.config.output_tanh = c.at("output_tanh").get<bool>();
      const json& l = j.at("loss");
      m.loss = parse_loss_kind(l.at("kind").get<std::string>());
      m.weights = {l.at("ctrl").get<double>(), l.at("state").get<double>(), l.at("pd").get<double>(), l.at("pd_scale").get<double>()};
      m.scalers = scalers_from_json(j.at("scalers").dump());
      m.training_json = j.at("training").dump();
      MISO_CHECK(members >= 1 && (m.kind == ModelKind::Ensemble || members == 1), "invalid member count ", members);
      MISO_CHECK(j.at("K").get<int>() == m.config.K * members, "metadata K ", j.at("K").get<int>(), " is not members x config K");
    } else {
      // A reference state_dict: the architecture from its flat string metadata.
      auto get = [&](const char* key) {
        auto f = st.metadata.find(key);
        MISO_CHECK(f != st.metadata.end(), "metadata '", key, "' is missing (neither a miso model nor an annotated state_dict)");
        return f->second;
      };
      m.task = get("task");
      m.config = default_config(m.task, std::stoi(get("K")));
      m.config.n_layer = std::stoi(get("n_layer"));
      m.config.n_head = std::stoi(get("n_head"));
      m.config.n_embd = std::stoi(get("n_embd"));
      m.config.src_dim = std::stoi(get("src_dim"));
      m.config.src_len = std::stoi(get("src_len"));
      m.config.out_dim = std::stoi(get("out_dim"));
    }
    check_config(m.config);
    const TaskShape ts = task_shape(m.task);
    if (!find_task(m.task).traits.toy_network)
      MISO_CHECK(m.config.src_dim == ts.nx + ts.nu && m.config.src_len == ts.horizon && m.config.out_dim == ts.nu,
                 "architecture (src_dim ", m.config.src_dim, ", src_len ", m.config.src_len, ", out_dim ", m.config.out_dim,
                 ") does not fit task '", m.task, "'");
    const auto specs = param_layout(m.config);
    m.members.resize(members);
    for (int i = 0; i < members; ++i) {
      m.members[i].resize(param_count(m.config));
      for (const auto& p : specs) {
        const auto v = st.f32(member_prefix(m, i) + p.name, p.shape);
        std::copy(v.begin(), v.end(), m.members[i].begin() + p.offset);
      }
    }
    const size_t expected = specs.size() * static_cast<size_t>(members);
    size_t model_tensors = 0;
    for (const auto& t : st.tensors) {
      const bool allowed = std::any_of(extra.begin(), extra.end(), [&](const std::string& p) { return t.name.rfind(p, 0) == 0; });
      if (!allowed) ++model_tensors;
    }
    if (model_tensors != expected) {
      for (const auto& t : st.tensors) {
        bool known = std::any_of(extra.begin(), extra.end(), [&](const std::string& p) { return t.name.rfind(p, 0) == 0; });
        for (int i = 0; i < members && !known; ++i)
          for (const auto& p : specs) known = known || t.name == member_prefix(m, i) + p.name;
        MISO_CHECK(known, "unexpected tensor '", t.name, "' for this architecture");
      }
    }
  } catch (const json::exception& e) {
    throw Error(what + ": invalid model metadata (" + e.what() + ")");
  } catch (const std::invalid_argument&) {
    throw Error(what + ": invalid model metadata (a number is not a number)");
  } catch (const Error& e) {
    throw Error(what + ": " + e.what());
  }
  return m;
}

Model load_model(const std::string& path) { return model_from_safetensors(io::read_safetensors(path), "model '" + path + "'"); }

void save_model(const std::string& path, const Model& model) {
  io::SafeTensors st;
  model_to_safetensors(model, st);
  io::write_safetensors(path, st);
}

}  // namespace miso::nn
