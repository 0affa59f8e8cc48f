// The initializer registry (miso/initializer.hpp) and its built-in rows, the paper's methods
// (spec/reference.md §8). Built-ins come first, added on first use (no static registrars: the linker
// drops them from static libraries), then whatever the program registers.
#include "miso/initializer.hpp"

#include <memory>

#include "host/core/named_registry.hpp"
#include "kernels/common/philox.hpp"
#include "miso/error.hpp"
#include "miso/evaluate.hpp"
#include "miso/nn/predictor.hpp"

namespace miso {

std::vector<float> tile_with_noise(const std::vector<float>& base /*(B,H,NU)*/, const InitializerInput& in, int K, int H,
                                   int NU, double sigma, std::uint64_t seed) {
  const int per = H * NU;
  MISO_CHECK(base.size() == static_cast<size_t>(in.B) * per, "tile_with_noise: base has ", base.size(),
             " values, expected B * H * NU = ", static_cast<size_t>(in.B) * per);
  std::vector<float> out(static_cast<size_t>(in.B) * K * per);
  for (int b = 0; b < in.B; ++b)
    for (int k = 0; k < K; ++k)
      for (int i = 0; i < per; ++i)  // Philox stream (seed; id, 0x9E37 marks perturbation noise, k)
        out[(static_cast<size_t>(b) * K + k) * per + i] =
            float(base[static_cast<size_t>(b) * per + i] + sigma * philox_normal(seed, in.ids[b], 0x9E37u, k, i));
  return out;
}

std::shared_ptr<const nn::Model> load_proposal_model(const InitializerSetup& s, const std::string& file, int K) {
  const std::string path = model_path(s.models_dir, s.task, file, K);
  auto model = std::make_shared<nn::Model>(nn::load_model(path));
  MISO_CHECK(model->task == s.task, path, " is a model for task '", model->task, "', not '", s.task, "'");
  if (model->kind == nn::ModelKind::Ensemble && model->candidates() > K) model->members.resize(K);
  MISO_CHECK(model->candidates() == K, path, " proposes ", model->candidates(), " candidates but K = ", K,
             " was asked for (train one with --K ", K, " or name it ", file, "-K", K, ".safetensors)");
  return model;
}

Proposer model_proposer(const InitializerSetup& s, const std::string& file, int K) {
  return model_proposer(load_proposal_model(s, file, K));
}

Proposer model_proposer(std::shared_ptr<const nn::Model> model) {
  // The model predicts at every step: its weights packed for the CPU forward once, here.
  std::shared_ptr<const nn::PackedModel> packed = nn::pack_model(*model);
  return [model, packed](const InitializerInput& in) {
    return nn::predict_candidates(*model, in.x0, in.reference, in.ws_controls, in.ws_states, in.B, packed.get());
  };
}

int initializer_proposals(const InitializerEntry& e, int K) {
  return e.proposes == CandidateCount::None ? 0 : e.proposes == CandidateCount::One ? 1 : K;
}

int initializer_candidates(const InitializerEntry& e, int K) {
  return initializer_proposals(e, K) + (e.with_warm_start ? 1 : 0);
}

Proposer make_proposer(const InitializerEntry& e, const InitializerSetup& s) {
  if (e.proposes == CandidateCount::None) return {};
  if (e.make) {
    Proposer p = e.make(s);
    MISO_CHECK(static_cast<bool>(p), "initializer '", e.name, "': its make() returned no proposer");
    return p;
  }
  return model_proposer(s, e.model, initializer_proposals(e, s.K));
}

namespace {

// The paper's methods, in the order of its tables.
std::vector<InitializerEntry> builtin_initializer_entries() {
  auto row = [](std::string name, std::string description, CandidateCount proposes, std::string model,
                bool with_warm_start = false, bool oracle_budget = false) {
    InitializerEntry e;
    e.name = std::move(name);
    e.description = std::move(description);
    e.proposes = proposes;
    e.model = std::move(model);
    e.with_warm_start = with_warm_start;
    e.oracle_budget = oracle_budget;
    return e;
  };
  using C = CandidateCount;
  std::vector<InitializerEntry> v;
  v.push_back(row("warm-start", "the previous solution shifted one step", C::None, "", true));
  v.push_back(row("warm-start-perturb", "K copies of the warm start + N(0, sigma^2)", C::K, ""));
  v.back().make = [](const InitializerSetup& s) -> Proposer {
    return [s](const InitializerInput& in) {
      const std::vector<float> ws(in.ws_controls, in.ws_controls + static_cast<size_t>(in.B) * s.shape.horizon * s.shape.nu);
      return tile_with_noise(ws, in, s.K, s.shape.horizon, s.shape.nu, s.perturb_sigma, s.seed);
    };
  };
  v.push_back(row("regression", "a K = 1 model", C::One, "regression"));
  v.push_back(row("regression-perturb", "K copies of the regression + N(0, sigma^2)", C::K, "regression"));
  v.back().make = [](const InitializerSetup& s) -> Proposer {
    const Proposer reg = model_proposer(s, "regression", 1);
    return [s, reg](const InitializerInput& in) {
      return tile_with_noise(reg(in), in, s.K, s.shape.horizon, s.shape.nu, s.perturb_sigma, s.seed);
    };
  };
  v.push_back(row("multi-output", "one model, K outputs, no MISO loss", C::K, "multi-output"));
  v.push_back(row("ensemble", "the first K models of an ensemble", C::K, "ensemble"));
  for (const char* loss : {"pd", "wta", "mix"})
    v.push_back(row(std::string("miso-") + loss, std::string("MISO, ") + loss + " loss", C::K, std::string("miso-") + loss));
  for (const char* loss : {"pd", "wta", "mix"})
    v.push_back(row(std::string("miso-") + loss + "-star", std::string("MISO*: miso-") + loss + " + the warm start as candidate 0",
                    C::K, std::string("miso-") + loss, true));
  v.push_back(row("oracle", "the warm start solved with the oracle's budget", C::None, "", true, true));
  return v;
}

void check_entry(const InitializerEntry& e) {
  MISO_CHECK(!e.name.empty(), "register_initializer: the name is empty");
  for (char c : e.name)
    MISO_CHECK((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-', "register_initializer: name '",
               e.name, "' may only use a-z, 0-9, '_' and '-' (it names CLI values and report rows)");
  if (e.proposes == CandidateCount::None) {
    MISO_CHECK(e.with_warm_start, "register_initializer '", e.name,
               "': it proposes no candidates, so it must add the warm start (with_warm_start)");
    MISO_CHECK(!e.make && e.model.empty(), "register_initializer '", e.name,
               "': it proposes no candidates but has a maker or a model");
  } else {
    MISO_CHECK(e.make || !e.model.empty(), "register_initializer '", e.name,
               "': it proposes candidates but has neither a maker (make) nor a model");
  }
}

host::NamedRegistry<InitializerEntry>& registry() {
  static host::NamedRegistry<InitializerEntry> r(builtin_initializer_entries(), check_entry);
  return r;
}

}  // namespace

void register_initializer(InitializerEntry entry) {
  registry().add(std::move(entry), "register_initializer: an initializer");
}

const InitializerEntry& find_initializer(const std::string& name) {
  if (const InitializerEntry* e = registry().find(name)) return *e;
  throw Error("unknown method '" + name + "' (registered initializers: " + registry().name_list() + ")");
}

bool has_initializer(const std::string& name) { return registry().find(name) != nullptr; }

std::vector<std::string> registered_initializer_names() { return registry().names(); }

std::vector<std::string> builtin_initializer_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& e : builtin_initializer_entries()) v.push_back(e.name);
    return v;
  }();
  return names;
}

std::string registered_initializer_list() { return registry().name_list(); }

}  // namespace miso
