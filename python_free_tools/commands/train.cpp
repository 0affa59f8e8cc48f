// `miso train`: trains the multi-output Transformer (or an ensemble of single-output ones) on a
// dataset file, with a progress line per epoch, a checkpoint at each validation and --resume.
// Under mpirun the ranks train data-parallel (host/dist/allreduce.hpp): each takes its slice of every
// batch, the gradients are summed over the ranks (MPI, or NCCL with --allreduce nccl), and every rank
// takes the same AdamW step; rank 0 alone prints and writes files.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>

#include "command_registry.hpp"
#include "host/dist/allreduce.hpp"
#include "host/io/dataset.hpp"
#include "host/nn/trainer.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"

namespace {

struct TrainFlags {
  std::string task, data, loss = "none", out, resume, checkpoint, allreduce = "mpi", backend = "cpu";
  int K = 32, epochs = 125, batch = 1024, ensemble = 0, val_every = 5, stop_after = -1;
  int layers = -1, heads = -1, width = -1;
  double state_weight = NAN, ctrl_weight = NAN, pd_weight = NAN, lr = NAN, dropout = NAN, weight_decay = 1e-4, clip = 2.0;
  double val_fraction = 0.2;
  uint64_t seed = 0;
  bool quiet = false;
};

std::string duration(double s) {
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  else std::snprintf(buf, sizeof buf, "%.0fs", s);
  return buf;
}

std::string default_checkpoint(const std::string& out) {
  const std::string ext = ".safetensors";
  if (out.size() > ext.size() && out.compare(out.size() - ext.size(), ext.size(), ext) == 0)
    return out.substr(0, out.size() - ext.size()) + ".ckpt" + ext;
  return out + ".ckpt";
}

MISO_COMMAND(
    "train",
    "Train a model on a dataset (safetensors from `miso datagen`). Writes the best model (by validation state "
    "loss; by total loss when the state weight is 0) to --out and a checkpoint at each validation to "
    "--checkpoint (default OUT.ckpt.safetensors); --resume CKPT continues to the same result as an "
    "uninterrupted run. Under `mpirun -np N` the ranks split every batch and sum their gradients (data parallel); "
    "the result equals one rank's up to float summation order.",
    [](CLI::App& sub) {
      auto f = std::make_shared<TrainFlags>();
      sub.add_option("--task", f->task, ::miso::tools::task_option_help())->required();
      sub.add_option("--data", f->data, "dataset file (safetensors)")->required();
      sub.add_option("--out", f->out, "model file to write (safetensors)")->required();
      sub.add_option("--K", f->K, "outputs per step (candidates)")->capture_default_str();
      sub.add_option("--loss", f->loss, "none | pd | wta | mix")->capture_default_str();
      sub.add_option("--ensemble", f->ensemble, "train an ensemble of this many single-output models instead (loss none)");
      sub.add_option("--state-weight", f->state_weight, "state-loss weight (default: the task's TaskTraits::loss_state, reference.md §3)");
      sub.add_option("--ctrl-weight", f->ctrl_weight, "control-loss weight (default: the task's TaskTraits::loss_ctrl)");
      sub.add_option("--pd-weight", f->pd_weight, "pairwise-distance weight for pd / mix (default: the task's TaskTraits::loss_pd)");
      sub.add_option("--epochs", f->epochs, "epochs")->capture_default_str();
      sub.add_option("--batch", f->batch, "batch size")->capture_default_str();
      sub.add_option("--lr", f->lr, "AdamW learning rate (default: the task's TaskTraits::learning_rate)");
      sub.add_option("--weight-decay", f->weight_decay, "AdamW decoupled weight decay")->capture_default_str();
      sub.add_option("--clip", f->clip, "global gradient-norm clip")->capture_default_str();
      sub.add_option("--seed", f->seed, "seed of the split, shuffles, init and dropout")->capture_default_str();
      sub.add_option("--val-fraction", f->val_fraction, "validation share of the data")->capture_default_str();
      sub.add_option("--val-every", f->val_every, "validate (and checkpoint) every N epochs, plus the first and last")
          ->capture_default_str();
      sub.add_option("--layers", f->layers, "Transformer blocks (default 4, the paper's; the toy: 1)");
      sub.add_option("--heads", f->heads, "attention heads (default 2; the toy: 1)");
      sub.add_option("--width", f->width, "embedding width (default 64; the toy: 1)");
      sub.add_option("--dropout", f->dropout, "dropout (default 0.1; the toy: 0)");
      sub.add_option("--checkpoint", f->checkpoint, "checkpoint file (default OUT.ckpt.safetensors)");
      sub.add_option("--resume", f->resume, "continue from this checkpoint");
      sub.add_option("--stop-after-epochs", f->stop_after, "stop after this many epochs of this call, as if interrupted (for tests)");
      sub.add_flag("--quiet", f->quiet, "no progress lines");
      sub.add_option("--backend", f->backend,
                     "cpu | cuda: where the forward, loss, backward and AdamW run (cuda: one GPU, same files and losses; "
                     "the same seed gives the same result on the same backend)")
          ->capture_default_str();
      sub.add_option("--allreduce", f->allreduce, "gradient sum under mpirun: mpi (host memory) | nccl (one GPU per rank)")
          ->capture_default_str();
      return [f]() {
        const miso::dist::Communicator& comm = miso::dist::Communicator::world();
        return miso::dist::run_ranked(comm, [&] {
          using namespace miso::nn;
          const miso::io::Dataset data = miso::io::load_dataset(f->data);
          MISO_CHECK(data.task == f->task, "--task ", f->task, " does not match the dataset's task '", data.task, "'");
          TrainOptions o;
          o.task = f->task;
          o.backend = miso::parse_backend(f->backend);
          o.loss = parse_loss_kind(f->loss);
          if (f->ensemble > 0) {
            MISO_CHECK(o.loss == LossKind::None, "--ensemble trains single-output models with --loss none");
            o.kind = ModelKind::Ensemble;
            o.members = f->ensemble;
          }
          o.config = default_config(f->task, f->ensemble > 0 ? 1 : f->K);
          if (f->layers >= 0) o.config.n_layer = f->layers;
          if (f->heads > 0) o.config.n_head = f->heads;
          if (f->width > 0) o.config.n_embd = f->width;
          if (!std::isnan(f->dropout)) o.config.dropout = f->dropout;
          o.weights = default_loss_weights(f->task, o.loss);
          if (!std::isnan(f->state_weight)) o.weights.state = f->state_weight;
          if (!std::isnan(f->ctrl_weight)) o.weights.ctrl = f->ctrl_weight;
          if (!std::isnan(f->pd_weight)) o.weights.pd = f->pd_weight;
          o.epochs = f->epochs;
          o.batch = f->batch;
          o.lr = std::isnan(f->lr) ? default_learning_rate(f->task) : f->lr;
          o.weight_decay = f->weight_decay;
          o.clip = f->clip;
          o.seed = f->seed;
          o.val_fraction = f->val_fraction;
          o.val_every = f->val_every;
          o.standardize = !miso::find_task(f->task).traits.toy_network;  // §10: the toy trains unstandardized
          o.best_out = f->out;
          o.checkpoint = f->checkpoint.empty() ? default_checkpoint(f->out) : f->checkpoint;
          o.resume = f->resume;
          o.stop_after_epochs = f->stop_after;
          std::unique_ptr<miso::dist::GradientAllReduce> grad_sum;
          if (comm.size() > 1) {
            MISO_CHECK(f->allreduce == "mpi" || f->allreduce == "nccl", "--allreduce must be mpi or nccl (got '", f->allreduce, "')");
            grad_sum = f->allreduce == "nccl" ? miso::dist::make_nccl_allreduce(comm) : miso::dist::make_mpi_allreduce(comm);
            o.data_parallel = miso::dist::data_parallel(comm, *grad_sum);
            if (!comm.root()) o.best_out = o.checkpoint = "";  // every rank holds the same model; rank 0 writes it
          }
          if (!f->quiet && comm.root())
            o.progress = [](const EpochReport& r) {
              std::printf("epoch %d/%d  %.0f samples/s  train %.5g", r.epoch, r.epochs, r.samples_per_s, r.train_loss);
              if (r.validated) std::printf("  val %.5g (ctrl %.4g state %.4g pd %.4g)", r.val.total, r.val.ctrl, r.val.state, r.val.pd);
              std::printf("  elapsed %s  ETA %s%s\n", duration(r.elapsed_s).c_str(), duration(r.eta_s).c_str(), r.improved ? "  *best" : "");
              std::fflush(stdout);
            };
          if (comm.size() > 1 && comm.root())
            std::printf("data parallel over %d ranks (%s gradient sum)\n", comm.size(), grad_sum->name().c_str());
          if (comm.root())
            std::printf("training %s on %lld %s instances: K %d, loss %s (ctrl %g, state %g, pd %g), %d epochs, batch %d, lr %g, on the %s\n",
                        o.kind == ModelKind::Ensemble ? ("an ensemble of " + std::to_string(o.members)).c_str() : "a Transformer",
                        static_cast<long long>(data.n), f->task.c_str(), o.kind == ModelKind::Ensemble ? o.members : o.config.K,
                        loss_kind_name(o.loss), o.weights.ctrl, o.weights.state, o.weights.pd, o.epochs, o.batch, o.lr,
                        o.backend == miso::Backend::Cuda ? "GPU" : "CPU");
          const TrainResult r = train_model(data, o);
          if (!comm.root()) return 0;
          save_model(f->out, r.best);
          std::printf("done: %d epochs, %.0f samples/s; best model -> %s, checkpoint -> %s\n", r.epochs_done, r.samples_per_s,
                      f->out.c_str(), o.checkpoint.c_str());
          return 0;
        });
      };
    });

}  // namespace
