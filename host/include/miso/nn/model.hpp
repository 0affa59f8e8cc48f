// The learned initializer: the paper's multi-output Transformer (spec/reference.md §1), or an
// ensemble of single-output ones, with the six feature scalers (§2.2) and the loss and training
// settings it was made with. Files: safetensors with the reference's PyTorch state_dict names
// (ensemble members prefixed "members.<i>."), metadata JSON under "miso" (see host/nn/model_file.cpp).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace miso::nn {

//! Architecture (reference.md §1). Shapes: input (B, src_len, src_dim), output (B, src_len, K, out_dim).
struct TransformerConfig {
  int n_layer = 4, n_head = 2, n_embd = 64;
  double dropout = 0.1;      //!< attention-probability, attention-residual and MLP-residual dropout (training only)
  int src_dim = 7, src_len = 40, out_dim = 2;
  int K = 1;                 //!< outputs per token (num_predictions)
  bool output_tanh = false;  //!< tanh on the outputs (only the toy example, §10)
};
//! The per-task table of reference.md §1 (src sizes from the task); "toy" gives §10's 1-wide model.
TransformerConfig default_config(const std::string& task, int K);

//! Per-feature standardization x_hat = (x - mean) / scale (sklearn StandardScaler, ddof 0, zero
//! variance -> scale 1). Empty vectors mean the identity.
struct Scaler {
  std::vector<double> mean, scale;
};
struct Scalers {
  Scaler current_state, reference, input_trajectory, state_trajectory, warm_start_input_trajectory,
      warm_start_state_trajectory;
};

enum class LossKind { None, Pd, Wta, Mix };
const char* loss_kind_name(LossKind k);  //!< "none", "pd", "wta", "mix"
LossKind parse_loss_kind(const std::string& s);

//! L_w = ctrl * L_ctrl + state * L_state (+ pd * L_pd), pairwise soft clip tanh(-pd_scale * d) (§3).
struct LossWeights {
  double ctrl = 1, state = 0, pd = 0, pd_scale = 0.1;
};
//! The reference's per-task weights (§3 table; toy §10) for a loss kind (pd weight 0 for none/wta).
LossWeights default_loss_weights(const std::string& task, LossKind kind);

enum class ModelKind { Transformer, Ensemble };

struct Model {
  ModelKind kind = ModelKind::Transformer;
  std::string task;
  TransformerConfig config;                  //!< of each member (ensembles: K = 1 per member)
  std::vector<std::vector<float>> members;   //!< flat parameters per member, state_dict order (param_layout)
  Scalers scalers;
  LossKind loss = LossKind::None;
  LossWeights weights;
  std::string training_json = "{}";          //!< training settings as written by the trainer
  int candidates() const { return config.K * static_cast<int>(members.size()); }  //!< K of the whole model
};

//! A model with freshly initialized weights (reference.md §1 init), identity scalers. Ensembles get
//! `members` members with seeds seed, seed+1, ...
Model make_model(const std::string& task, const TransformerConfig& config, ModelKind kind, int members, uint64_t seed);

//! Loads a miso model file, or a plain reference state_dict file whose metadata carries the
//! architecture (task, K, n_layer, n_head, n_embd, src_dim, src_len, out_dim as strings). Checks
//! every tensor name, shape and dtype; refuses missing, extra, truncated or inconsistent content,
//! sizes the tensors present do not back (checked before allocating), non-finite weights, and
//! scalers that do not fit the task or have a scale <= 0.
Model load_model(const std::string& path);
//! Writes atomically (temp file + rename).
void save_model(const std::string& path, const Model& model);

//! Raw network evaluation, eval mode: src (B, src_len, src_dim) standardized features ->
//! out (B, src_len, candidates(), out_dim) standardized outputs (ensembles concatenated along K).
void model_forward(const Model& model, const float* src, int B, float* out);

//! A model's Linear weights laid out once as the CPU forward's products read them (model_forward above
//! repacks every one on every call: about a tenth of a batch-1 forward). For a model evaluated many
//! times, as an initializer or a planner does. It refers to the model's weights by address, so it
//! holds while they stay where they are and unchanged; a forward given it with another model refuses.
struct PackedModel;
std::shared_ptr<const PackedModel> pack_model(const Model& model);
//! model_forward with the weights packed by pack_model(model): the same outputs, bit for bit.
void model_forward(const Model& model, const float* src, int B, float* out, const PackedModel* packed);

}  // namespace miso::nn
