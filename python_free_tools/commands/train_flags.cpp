// See train_flags.hpp.
#include "commands/train_flags.hpp"

#include <cmath>

#include "command_registry.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"
#include "miso/task_registry.hpp"

namespace miso::tools {

namespace {
std::string duration(double s) {
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  else std::snprintf(buf, sizeof buf, "%.0fs", s);
  return buf;
}
}  // namespace

void add_train_flags(CLI::App& sub, TrainFlags& f) {
  sub.add_option("--task", f.task, task_option_help())->required();
  sub.add_option("--data", f.data, "dataset file (safetensors)")->required();
  sub.add_option("--out", f.out, "model file to write once training completes (safetensors)")->required();
  sub.add_option("--K", f.K, "outputs per step (candidates)")->capture_default_str();
  sub.add_option("--loss", f.loss, "none | pd | wta | mix")->capture_default_str();
  sub.add_option("--ensemble", f.ensemble, "train an ensemble of this many (>= 1) single-output models instead (loss none)");
  sub.add_option("--state-weight", f.state_weight, "state-loss weight (default: the task's TaskTraits::loss_state, reference.md §3)");
  sub.add_option("--ctrl-weight", f.ctrl_weight, "control-loss weight (default: the task's TaskTraits::loss_ctrl)");
  sub.add_option("--pd-weight", f.pd_weight, "pairwise-distance weight for pd / mix (default: the task's TaskTraits::loss_pd)");
  sub.add_option("--epochs", f.epochs, "epochs")->capture_default_str();
  sub.add_option("--batch", f.batch, "batch size")->capture_default_str();
  sub.add_option("--lr", f.lr, "AdamW learning rate (default: the task's TaskTraits::learning_rate)");
  sub.add_option("--weight-decay", f.weight_decay, "AdamW decoupled weight decay")->capture_default_str();
  sub.add_option("--clip", f.clip, "global gradient-norm clip")->capture_default_str();
  sub.add_option("--seed", f.seed, "seed of the split, shuffles, init and dropout")->capture_default_str();
  sub.add_option("--val-fraction", f.val_fraction, "validation share of the data")->capture_default_str();
  sub.add_option("--val-every", f.val_every, "validate (and checkpoint) every N epochs, plus the first and last")->capture_default_str();
  sub.add_option("--layers", f.layers, "Transformer blocks (default 4, the paper's; the toy: 1)");
  sub.add_option("--heads", f.heads, "attention heads (default 2; the toy: 1)");
  sub.add_option("--width", f.width, "embedding width (default 64; the toy: 1)");
  sub.add_option("--dropout", f.dropout, "dropout (default 0.1; the toy: 0)");
  sub.add_option("--checkpoint", f.checkpoint, "checkpoint file (default OUT.ckpt.safetensors)");
  sub.add_option("--resume", f.resume, "continue from this checkpoint");
  sub.add_option("--stop-after-epochs", f.stop_after, "stop after this many (>= 0) epochs of this call, as if interrupted (for tests)");
  sub.add_option("--time-limit-min", f.time_limit_min,
                 "stop before this many minutes have passed: after the last epoch that fits, write a checkpoint and exit 3 "
                 "(--resume continues it to the result of an uninterrupted run); 0: no limit")
      ->capture_default_str();
  sub.add_flag("--quiet", f.quiet, "no progress lines");
  sub.add_option("--backend", f.backend,
                 "cpu | cuda: where the forward, loss, backward and AdamW run (cuda: one GPU, same files and losses; "
                 "the same seed gives the same result on the same backend)")
      ->capture_default_str();
  sub.add_option("--allreduce", f.allreduce, "gradient sum under mpirun: mpi (host memory) | nccl (one GPU per rank)")->capture_default_str();
}

nn::TrainOptions train_options_from(const TrainFlags& f) {
  using namespace nn;
  auto finite = [](double v) { return std::isfinite(v); };
  MISO_CHECK(f.epochs >= 1, "--epochs must be >= 1 (got ", f.epochs, ")");
  MISO_CHECK(f.batch >= 1, "--batch must be >= 1 (got ", f.batch, ")");
  MISO_CHECK(f.val_every >= 1, "--val-every must be >= 1 (got ", f.val_every, ")");
  MISO_CHECK(f.K >= 1, "--K must be >= 1 (got ", f.K, ")");
  MISO_CHECK(!f.ensemble || *f.ensemble >= 1, "--ensemble must be >= 1 members (got ", f.ensemble.value_or(0), ")");
  MISO_CHECK(!f.lr || (finite(*f.lr) && *f.lr > 0), "--lr must be a positive number (got ", f.lr.value_or(0), ")");
  MISO_CHECK(finite(f.clip) && f.clip > 0, "--clip must be a positive number (got ", f.clip, ")");
  MISO_CHECK(finite(f.weight_decay) && f.weight_decay >= 0, "--weight-decay must be >= 0 (got ", f.weight_decay, ")");
  MISO_CHECK(finite(f.time_limit_min) && f.time_limit_min >= 0, "--time-limit-min must be >= 0 (got ", f.time_limit_min, ")");
  MISO_CHECK(finite(f.val_fraction) && f.val_fraction >= 0 && f.val_fraction < 1, "--val-fraction must be in [0, 1) (got ",
             f.val_fraction, ")");
  MISO_CHECK(!f.stop_after || *f.stop_after >= 0, "--stop-after-epochs must be >= 0 (got ", f.stop_after.value_or(0), ")");
  MISO_CHECK(!f.layers || *f.layers >= 0, "--layers must be >= 0 (got ", f.layers.value_or(0), ")");
  MISO_CHECK(!f.heads || *f.heads >= 1, "--heads must be >= 1 (got ", f.heads.value_or(0), ")");
  MISO_CHECK(!f.width || *f.width >= 1, "--width must be >= 1 (got ", f.width.value_or(0), ")");
  MISO_CHECK(!f.dropout || (finite(*f.dropout) && *f.dropout >= 0 && *f.dropout < 1), "--dropout must be in [0, 1) (got ",
             f.dropout.value_or(0), ")");
  for (const auto& [flag, v] : {std::pair<const char*, const std::optional<double>&>{"--state-weight", f.state_weight},
                                {"--ctrl-weight", f.ctrl_weight}, {"--pd-weight", f.pd_weight}})
    MISO_CHECK(!v || (finite(*v) && *v >= 0), flag, " must be a finite number >= 0 (got ", v.value_or(0), ")");
  TrainOptions o;
  o.task = f.task;
  o.backend = parse_backend(f.backend);
  o.loss = parse_loss_kind(f.loss);
  if (f.ensemble) {
    MISO_CHECK(o.loss == LossKind::None, "--ensemble trains single-output models with --loss none");
    o.kind = ModelKind::Ensemble;
    o.members = *f.ensemble;
  }
  o.config = default_config(f.task, f.ensemble ? 1 : f.K);
  if (f.layers) o.config.n_layer = *f.layers;
  if (f.heads) o.config.n_head = *f.heads;
  if (f.width) o.config.n_embd = *f.width;
  if (f.dropout) o.config.dropout = *f.dropout;
  MISO_CHECK(o.config.n_embd % o.config.n_head == 0, "--width ", o.config.n_embd, " must be divisible by --heads ",
             o.config.n_head);
  o.weights = default_loss_weights(f.task, o.loss);
  if (f.state_weight) o.weights.state = *f.state_weight;
  if (f.ctrl_weight) o.weights.ctrl = *f.ctrl_weight;
  if (f.pd_weight) o.weights.pd = *f.pd_weight;
  o.epochs = f.epochs;
  o.batch = f.batch;
  o.lr = f.lr ? *f.lr : default_learning_rate(f.task);
  o.weight_decay = f.weight_decay;
  o.clip = f.clip;
  o.seed = f.seed;
  o.val_fraction = f.val_fraction;
  o.val_every = f.val_every;
  o.standardize = !find_task(f.task).traits.toy_network;  // §10: the toy trains unstandardized
  o.checkpoint = f.checkpoint.empty() ? default_checkpoint(f.out) : f.checkpoint;
  o.resume = f.resume;
  o.stop_after_epochs = f.stop_after ? *f.stop_after : -1;  // TrainOptions: < 0 runs to the end
  o.time_limit_s = 60.0 * f.time_limit_min;
  return o;
}

std::string default_checkpoint(const std::string& out) {
  const std::string ext = ".safetensors";
  if (out.size() > ext.size() && out.compare(out.size() - ext.size(), ext.size(), ext) == 0)
    return out.substr(0, out.size() - ext.size()) + ".ckpt" + ext;
  return out + ".ckpt";
}

void print_epoch(std::FILE* to, const nn::EpochReport& r) {
  std::fprintf(to, "epoch %d/%d  %.0f samples/s  train %.5g", r.epoch, r.epochs, r.samples_per_s, r.train_loss);
  if (r.validated) std::fprintf(to, "  val %.5g (ctrl %.4g state %.4g pd %.4g)", r.val.total, r.val.ctrl, r.val.state, r.val.pd);
  std::fprintf(to, "  elapsed %s  ETA %s%s\n", duration(r.elapsed_s).c_str(), duration(r.eta_s).c_str(), r.improved ? "  *best" : "");
  std::fflush(to);
}

}  // namespace miso::tools
