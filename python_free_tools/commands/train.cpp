// `miso train`: trains the multi-output Transformer (or an ensemble of single-output ones) on a
// dataset file, with a progress line per epoch, a checkpoint at each validation and --resume.
// Under mpirun the ranks train data-parallel (host/dist/allreduce.hpp): each takes its slice of every
// batch, the gradients are summed over the ranks (MPI, or NCCL with --allreduce nccl), and every rank
// takes the same AdamW step; rank 0 alone prints and writes files. The flags and their translation
// into TrainOptions are train_flags.hpp's, shared with `miso train-jobs`.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "command_registry.hpp"
#include "commands/train_flags.hpp"
#include "host/dist/allreduce.hpp"
#include "host/io/dataset.hpp"
#include "host/nn/trainer.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"

namespace {

using miso::tools::TrainFlags;

MISO_COMMAND(
    "train",
    "Train a model on a dataset (safetensors from `miso datagen`). Writes the best model (by validation state "
    "loss; by total loss when the state weight is 0) to --out once training is complete, and a checkpoint at each "
    "validation to --checkpoint (default OUT.ckpt.safetensors); --resume CKPT continues to the same result as an "
    "uninterrupted run; --time-limit-min stops early with a checkpoint (exit 3). Under `mpirun -np N` the ranks split every batch and sum their gradients (data parallel); "
    "the result equals one rank's up to float summation order.",
    [](CLI::App& sub) {
      auto f = std::make_shared<TrainFlags>();
      miso::tools::add_train_flags(sub, *f);
      return [f]() {
        const miso::dist::Communicator& comm = miso::dist::Communicator::world();
        return miso::dist::run_ranked(comm, [&] {
          using namespace miso::nn;
          TrainOptions o = miso::tools::train_options_from(*f);  // every flag checked before anything is read or trained
          // A folder that is not there would fail the first checkpoint, or the final --out after all epochs.
          for (const std::string& p : {f->out, o.checkpoint}) {
            const std::filesystem::path dir = std::filesystem::path(p).parent_path();
            std::error_code ec;
            MISO_CHECK(dir.empty() || std::filesystem::is_directory(dir, ec), "cannot write '", p, "': the folder '", dir.string(),
                       "' does not exist");
          }
          const miso::io::Dataset data = miso::io::load_dataset(f->data);
          MISO_CHECK(data.task == f->task, "--task ", f->task, " does not match the dataset's task '", data.task, "'");
          std::unique_ptr<miso::dist::GradientAllReduce> grad_sum;
          if (comm.size() > 1) {
            MISO_CHECK(f->allreduce == "mpi" || f->allreduce == "nccl", "--allreduce must be mpi or nccl (got '", f->allreduce, "')");
            grad_sum = f->allreduce == "nccl" ? miso::dist::make_nccl_allreduce(comm) : miso::dist::make_mpi_allreduce(comm);
            o.data_parallel = miso::dist::data_parallel(comm, *grad_sum);
            if (!comm.root()) o.checkpoint = "";  // every rank holds the same model; rank 0 writes it
          }
          if (!f->quiet && comm.root())
            o.progress = [](const EpochReport& r) { miso::tools::print_epoch(stdout, r); };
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
          if (!r.complete) {  // --out is written once, when training is complete
            std::printf("stopped at epoch %d of %d (%s); --out not written; continue with --resume %s\n", r.epochs_done,
                        o.epochs, o.time_limit_s > 0 ? "time limit" : "--stop-after-epochs", o.checkpoint.c_str());
            return o.time_limit_s > 0 ? 3 : 0;
          }
          save_model(f->out, r.best);
          std::printf("done: %d epochs, %.0f samples/s; best model -> %s, checkpoint -> %s\n", r.epochs_done, r.samples_per_s,
                      f->out.c_str(), o.checkpoint.c_str());
          return 0;
        });
      };
    });

}  // namespace
