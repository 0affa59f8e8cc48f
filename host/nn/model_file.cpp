// Model construction and files; see miso/nn/model.hpp and model_file.hpp (the forward pass of a
// loaded model: model_forward.cpp).
#include "host/nn/model_file.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <nlohmann/json.hpp>

#include "host/io/json_checked.hpp"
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

namespace {
json scaler_json(const Scaler& s) { return {{"mean", s.mean}, {"scale", s.scale}}; }
Scaler scaler_from(const json& j, const char* name) {
  MISO_CHECK(j.is_object() && j.contains(name) && j[name].is_object() && j[name].contains("mean") && j[name].contains("scale"),
             "model metadata: scaler '", name, "' is missing");
  for (const char* part : {"mean", "scale"}) {
    const json& v = j[name][part];
    MISO_CHECK(v.is_array(), "model metadata: scaler '", name, "' ", part, " is not an array of numbers");
    for (size_t i = 0; i < v.size(); ++i)
      MISO_CHECK(v[i].is_number(), "model metadata: scaler '", name, "' ", part, "[", i, "] is not a number (got ", v[i].dump(), ")");
  }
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
  const json j = io::parse_json_strict(text, "model metadata: scalers");
  Scalers s;
#define MISO_X(f) s.f = scaler_from(j, #f);
  MISO_SCALER_FIELDS(MISO_X)
#undef MISO_X
  return s;
}

void check_scalers(const Scalers& s, const std::string& task) {
  const TaskShape ts = task_shape(task);
  auto check = [&](const Scaler& sc, const char* name, int dim, const char* dim_name) {
    MISO_CHECK(sc.mean.size() == sc.scale.size(), "scaler '", name, "' has ", sc.mean.size(), " means but ", sc.scale.size(), " scales");
    if (sc.mean.empty()) return;  // the identity
    MISO_CHECK(static_cast<int64_t>(sc.mean.size()) == dim, "scaler '", name, "' has ", sc.mean.size(), " features, task '", task,
               "' has ", dim, " (", dim_name, ")");
    for (size_t i = 0; i < sc.mean.size(); ++i) {
      MISO_CHECK(std::isfinite(sc.mean[i]), "scaler '", name, "' mean[", i, "] = ", sc.mean[i], " is not finite");
      MISO_CHECK(std::isfinite(sc.scale[i]) && sc.scale[i] > 0, "scaler '", name, "' scale[", i, "] = ", sc.scale[i],
                 " is not a positive finite number");
    }
  };
  check(s.current_state, "current_state", ts.nx, "nx");
  check(s.reference, "reference", ts.nx, "nx");
  check(s.input_trajectory, "input_trajectory", ts.nu, "nu");
  check(s.state_trajectory, "state_trajectory", ts.nx, "nx");
  check(s.warm_start_input_trajectory, "warm_start_input_trajectory", ts.nu, "nu");
  check(s.warm_start_state_trajectory, "warm_start_state_trajectory", ts.nx, "nx");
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

namespace {

// Parameters of one member, computed without forming param_layout (which holds 6 entries per layer)
// and in 128 bits, so that any metadata can be compared with the tensors present.
__int128 param_count_wide(const TransformerConfig& c) { return transformer_param_layout<__int128>(c).count; }

std::string architecture_string(const TransformerConfig& c, int members) {
  return "n_layer " + std::to_string(c.n_layer) + ", n_head " + std::to_string(c.n_head) + ", n_embd " + std::to_string(c.n_embd) +
         ", src_dim " + std::to_string(c.src_dim) + ", src_len " + std::to_string(c.src_len) + ", out_dim " +
         std::to_string(c.out_dim) + ", K " + std::to_string(c.K) + ", members " + std::to_string(members);
}

// The first tensor of the layout that is missing or has the wrong dtype or shape, over a prefix of the
// layout that the file could hold at all (so that huge n_layer or members cost nothing): "" if none.
std::string first_layout_problem(const io::SafeTensors& st, const Model& m, int members, int64_t tensors) {
  TransformerConfig c = m.config;
  c.n_layer = static_cast<int>(std::min<int64_t>(c.n_layer, tensors));
  const int64_t shown = std::min<int64_t>(members, tensors / 6 + 1);
  const auto specs = param_layout(c);
  for (int64_t i = 0; i < shown; ++i)
    for (const auto& p : specs) {
      try {
        st.f32(member_prefix(m, static_cast<int>(i)) + p.name, p.shape);
      } catch (const Error& e) {
        return e.what();
      }
    }
  return "";
}

}  // namespace

Model model_from_safetensors(const io::SafeTensors& st, const std::string& what, const std::vector<std::string>& extra) {
  Model m;
  int members = 1;
  auto is_extra = [&](const std::string& name) {
    return std::any_of(extra.begin(), extra.end(), [&](const std::string& p) { return name.rfind(p, 0) == 0; });
  };
  try {
    auto it = st.metadata.find("miso");
    if (it != st.metadata.end()) {
      const json j = io::parse_json_strict(it->second, "metadata 'miso'");
      MISO_CHECK(j.is_object(), "metadata 'miso' is not a JSON object");
      MISO_CHECK(j.value("format", "") == "miso-model", "metadata format is not 'miso-model'");
      // Integers are read whole and range-checked (get<int>() read 2^32 + 2 as 2).
      auto integer = [](const json& o, const char* key, int64_t lo, const std::string& name) {
        return static_cast<int>(io::json_integer(o, key, lo, INT_MAX, name));
      };
      const int version = integer(j, "version", INT_MIN, "metadata version");
      MISO_CHECK(version == kModelFormatVersion, "unsupported model format version ", version, " (this build reads ",
                 kModelFormatVersion, ")");
      const std::string kind = j.at("kind").get<std::string>();
      MISO_CHECK(kind == "transformer" || kind == "ensemble", "unknown model kind '", kind, "'");
      m.kind = kind == "ensemble" ? ModelKind::Ensemble : ModelKind::Transformer;
      members = integer(j, "members", 1, "metadata members");
      MISO_CHECK(m.kind == ModelKind::Ensemble || members == 1, "invalid member count ", members, " for a plain transformer");
      m.task = j.at("task").get<std::string>();
      const json& c = j.at("config");
      m.config.n_layer = integer(c, "n_layer", 0, "config n_layer");
      m.config.n_head = integer(c, "n_head", 1, "config n_head");
      m.config.n_embd = integer(c, "n_embd", 1, "config n_embd");
      MISO_CHECK(c.at("dropout").is_number(), "config dropout is not a number");
      m.config.dropout = c.at("dropout").get<double>();
      m.config.src_dim = integer(c, "src_dim", 1, "config src_dim");
      m.config.src_len = integer(c, "src_len", 1, "config src_len");
      m.config.out_dim = integer(c, "out_dim", 1, "config out_dim");
      m.config.K = integer(c, "K", 1, "config K");
      m.config.output_tanh = c.at("output_tanh").get<bool>();
      const json& l = j.at("loss");
      m.loss = parse_loss_kind(l.at("kind").get<std::string>());
      double* weights[] = {&m.weights.ctrl, &m.weights.state, &m.weights.pd, &m.weights.pd_scale};
      const char* weight_names[] = {"ctrl", "state", "pd", "pd_scale"};
      for (int i = 0; i < 4; ++i) {
        const json& v = l.at(weight_names[i]);
        MISO_CHECK(v.is_number() && std::isfinite(v.get<double>()), "loss weight '", weight_names[i], "' is not a finite number (got ",
                   v.dump(), ")");
        *weights[i] = v.get<double>();
      }
      m.scalers = scalers_from_json(j.at("scalers").dump());
      m.training_json = j.at("training").dump();
      const int64_t K_total = io::json_integer(j, "K", 1, INT_MAX, "metadata K");
      MISO_CHECK(K_total == static_cast<int64_t>(m.config.K) * members, "metadata K ", K_total, " is not members x config K");
    } else {
      // A reference state_dict: the architecture from its flat string metadata.
      auto get = [&](const char* key) {
        auto f = st.metadata.find(key);
        MISO_CHECK(f != st.metadata.end(), "metadata '", key, "' is missing (neither a miso model nor an annotated state_dict)");
        return f->second;
      };
      // Whole decimal integers ("2 layers" read as 2 with std::stoi, and 2^32 + 2 threw std::out_of_range).
      auto integer = [&](const char* key, int64_t lo) {
        return static_cast<int>(io::parse_integer(get(key), lo, INT_MAX, std::string("metadata '") + key + "'"));
      };
      m.task = get("task");
      m.config = default_config(m.task, integer("K", 1));
      m.config.n_layer = integer("n_layer", 0);
      m.config.n_head = integer("n_head", 1);
      m.config.n_embd = integer("n_embd", 1);
      m.config.src_dim = integer("src_dim", 1);
      m.config.src_len = integer("src_len", 1);
      m.config.out_dim = integer("out_dim", 1);
    }
    check_config(m.config);
    const TaskShape ts = task_shape(m.task);
    // src_len and out_dim fix the forward's output, [B][src_len][K][out_dim], which the predictor reads as
    // [B][H][K][NU]: the toy's network too (its input is zeros, its src_dim free); a toy model with
    // out_dim 2 overflowed predict_candidates' buffer (fuzz find, tests/fuzz/regressions/model/).
    const bool toy = find_task(m.task).traits.toy_network;
    MISO_CHECK((toy || m.config.src_dim == ts.nx + ts.nu) && m.config.src_len == ts.horizon && m.config.out_dim == ts.nu,
                 "architecture (src_dim ", m.config.src_dim, ", src_len ", m.config.src_len, ", out_dim ", m.config.out_dim,
                 ") does not fit task '", m.task, "'");
    check_scalers(m.scalers, m.task);

    // Every size the metadata gives is held against the tensors present before anything is allocated
    // (a 17 KB file said n_layer 2147483647, or 10^8 members, and the layout alone took gigabytes).
    int64_t tensors = 0, floats = 0;
    for (const auto& t : st.tensors)
      if (!is_extra(t.name)) {
        ++tensors;
        floats += t.dtype == io::Dtype::F32 ? t.numel() : 0;
      }
    auto first_problem = [&] {
      const std::string p = first_layout_problem(st, m, members, tensors);
      return p.empty() ? p : " (" + p + ")";
    };
    MISO_CHECK(members <= tensors / 6, "metadata members ", members, " needs at least ", 6 * static_cast<int64_t>(members),
               " tensors, the file holds ", tensors, first_problem());
    const int64_t per_member = 6 + 6 * static_cast<int64_t>(m.config.n_layer);
    MISO_CHECK(per_member * members <= tensors, "metadata n_layer ", m.config.n_layer, " needs ", per_member, " tensors per member (",
               members, " members), the file holds ", tensors, first_problem());
    const std::string enc = member_prefix(m, 0) + "transformer.src_enc.weight";
    if (st.has(enc)) {
      const auto& shape = st.get(enc).shape;
      MISO_CHECK(shape.size() == 2 && shape[0] == m.config.n_embd, "metadata n_embd ", m.config.n_embd, " does not match tensor '",
                 enc, "' of shape ", io::shape_string(shape));
    }
    const __int128 needed = param_count_wide(m.config) * members;
    MISO_CHECK(needed <= floats, "the architecture in the metadata (", architecture_string(m.config, members), ") needs ",
               static_cast<long double>(needed), " float32 parameters, the file's tensors hold ", floats, first_problem());

    const auto specs = param_layout(m.config);
    m.members.resize(members);
    for (int i = 0; i < members; ++i) {
      m.members[i].resize(param_count(m.config));
      for (const auto& p : specs) {
        const std::string name = member_prefix(m, i) + p.name;
        const auto v = st.f32(name, p.shape);
        for (size_t k = 0; k < v.size(); ++k)
          MISO_CHECK(std::isfinite(v[k]), "tensor '", name, "' holds a non-finite weight (", v[k], ") at index ", k);
        std::copy(v.begin(), v.end(), m.members[i].begin() + p.offset);
      }
    }
    const size_t expected = specs.size() * static_cast<size_t>(members);
    if (static_cast<size_t>(tensors) != expected) {
      for (const auto& t : st.tensors) {
        bool known = is_extra(t.name);
        for (int i = 0; i < members && !known; ++i)
          for (const auto& p : specs) known = known || t.name == member_prefix(m, i) + p.name;
        MISO_CHECK(known, "unexpected tensor '", t.name, "' for this architecture");
      }
    }
  } catch (const json::exception& e) {
    throw Error(what + ": invalid model metadata (" + e.what() + ")");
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
