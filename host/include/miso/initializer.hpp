// Initializers by name, at run time: what turns a batch of problems and their warm starts into the
// initial candidates an optimizer refines (spec/reference.md §8: warm start, perturbations,
// regression, multi-output, ensemble, MISO pd/wta/mix, MISO*, oracle). `miso eval` (run_eval), its
// --help and method_names() all read this one table; the built-ins (host/eval/initializers.cpp) are
// registered exactly like a user's:
//
//   miso::InitializerEntry e;
//   e.name = "zero";                               // `miso eval --methods zero` after this
//   e.proposes = miso::CandidateCount::One;        // one candidate per problem
//   e.make = [](const miso::InitializerSetup& s) -> miso::Proposer {
//     const int per = s.shape.horizon * s.shape.nu;
//     return [per](const miso::InitializerInput& in) { return std::vector<float>(size_t(in.B) * per, 0.f); };
//   };
//   miso::register_initializer(std::move(e));
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "miso/task_registry.hpp"

namespace miso {
namespace nn {
struct Model;
}

//! B problem instances, float32, physical units.
struct InitializerInput {
  int B = 0;
  const float* x0 = nullptr;           //!< (B, NX)
  const float* reference = nullptr;    //!< (B, H+1, NX)
  const float* ws_controls = nullptr;  //!< (B, H, NU) the warm start
  const float* ws_states = nullptr;    //!< (B, H+1, NX)
  const std::uint32_t* ids = nullptr;  //!< (B) each instance's RNG stream id (step_stream_id)
};

//! What an initializer is made from, once per evaluation (EvalOptions' fields of the same names).
struct InitializerSetup {
  std::string task;
  TaskShape shape;
  int K = 0;                    //!< the evaluation's K
  std::string models_dir;       //!< models are read from model_path(models_dir, task, file, K)
  double perturb_sigma = 0.01;  //!< the perturbation baselines' N(0, sigma^2)
  std::uint64_t seed = 0;       //!< noise seed
};

//! Candidates (B, n, H, NU) for the instances, n = initializer_proposals(entry, K). The sequential
//! setting calls it with B = 1 at every step, from several threads at once (one per episode in
//! flight): it must not modify shared state without a lock.
using Proposer = std::function<std::vector<float>(const InitializerInput&)>;

//! How many candidates an initializer proposes per problem (before the warm start, if it adds it).
enum class CandidateCount {
  None,  //!< nothing: the warm start alone (with_warm_start must be set)
  One,   //!< one, whatever K is (regression)
  K,     //!< the evaluation's K
};

//! One initializer: a row of the table.
struct InitializerEntry {
  std::string name;                             //!< [a-z0-9_-], what `--methods` takes
  std::string description;                      //!< one line for --help
  CandidateCount proposes = CandidateCount::K;  //!< its own candidates per problem
  //! The model file it reads (<models_dir>/<task>/<model>[-K<k>].safetensors); empty: none. With
  //! `make` empty, the initializer is that model's candidates (k = 1 for CandidateCount::One, else K).
  std::string model;
  bool with_warm_start = false;                 //!< the warm start is added as candidate 0 (MISO*)
  bool oracle_budget = false;                   //!< solved with the oracle's budget instead of the online one
  //! Makes the proposer once per evaluation (load models here, so a missing one fails before any
  //! solve). Empty: the model's candidates, or (CandidateCount::None) no proposer at all.
  std::function<Proposer(const InitializerSetup&)> make;
};

/**
 * @brief Adds an initializer. Throws miso::Error if the name is empty, has characters other than
 * [a-z0-9_-] or is already registered, or the entry is inconsistent (proposes nothing but does not
 * add the warm start or has a maker; proposes candidates with neither a maker nor a model).
 * Thread-safe; entries are never removed, so references stay valid.
 */
void register_initializer(InitializerEntry entry);

//! The initializer called `name`; throws miso::Error listing the registered names otherwise.
const InitializerEntry& find_initializer(const std::string& name);
bool has_initializer(const std::string& name);
std::vector<std::string> registered_initializer_names();  //!< in registration order (built-ins first)
std::string registered_initializer_list();                //!< "warm-start, warm-start-perturb, ..." for messages
std::vector<std::string> builtin_initializer_names();     //!< the paper's methods, in its tables' order

//! Candidates the entry's proposer returns per problem at this K (0, 1 or K).
int initializer_proposals(const InitializerEntry& e, int K);
//! Candidates handed to the optimizer per problem: the proposals, plus one for the warm start.
int initializer_candidates(const InitializerEntry& e, int K);
//! The entry's proposer for this setup (its `make`, or the model's); empty for CandidateCount::None.
Proposer make_proposer(const InitializerEntry& e, const InitializerSetup& setup);

//! A model's K candidates (K = model.candidates(); an ensemble file with more members uses its
//! first K). Loads model_path(setup.models_dir, setup.task, file, K) now; throws if it is missing,
//! for another task, or proposes another number of candidates.
Proposer model_proposer(const InitializerSetup& setup, const std::string& file, int K);
//! The model model_proposer proposes with (loaded and checked the same way), for a backend that runs it itself.
std::shared_ptr<const nn::Model> load_proposal_model(const InitializerSetup& setup, const std::string& file, int K);
//! The proposer of a model already loaded (load_proposal_model): its candidates for the instances.
Proposer model_proposer(std::shared_ptr<const nn::Model> model);

//! K copies of base (B, H, NU) plus N(0, sigma^2) noise from the Philox stream (seed; id, 0x9E37, k):
//! the perturbation baselines. Returns (B, K, H, NU).
std::vector<float> tile_with_noise(const std::vector<float>& base, const InitializerInput& in, int K, int H, int NU,
                                   double sigma, std::uint64_t seed);

}  // namespace miso
