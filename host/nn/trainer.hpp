// Training (reference.md §4, port.md): seeded 80/20 split, scalers fitted on the training split,
// shuffled mini-batches, dropout in training only, AdamW + global-norm clipping, validation at the
// first epoch, every val_every epochs and the last, a checkpoint at each validation, best model by
// validation state loss (by validation total loss when the state weight is 0, port.md's fix).
// Resuming from a checkpoint continues to the same bits as an uninterrupted run: shuffles and
// dropout masks are pure functions of (seed, member, epoch / step).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "host/io/dataset.hpp"
#include "miso/nn/losses.hpp"
#include "miso/nn/model.hpp"
#include "miso/solve.hpp"  // Backend

namespace miso::nn {

struct EpochReport {
  int epoch = 0, epochs = 0;      //!< 1-based epoch just finished, of epochs
  double train_loss = 0;          //!< sample-weighted mean of the batch losses (member mean for ensembles)
  bool validated = false;
  LossTerms val;                  //!< when validated
  bool improved = false;          //!< this validation is the new best
  double samples_per_s = 0;       //!< training samples (x members) per second in this epoch
  double eta_s = 0, elapsed_s = 0;
};

//! Data parallelism (filled by host/dist from MPI or NCCL): rank `rank` of `size` trains on its
//! contiguous slice of every batch, and the sums below add a buffer over all ranks in place (called,
//! when set, after each backward and before clipping; after each epoch with its loss sum and count),
//! so every rank takes the same AdamW step on the whole batch's gradient. Default: one rank.
struct DataParallel {
  int rank = 0, size = 1;
  std::function<void(float* grads /*(n)*/, int64_t n)> sum_gradients;
  std::function<void(double* values /*(n)*/, int64_t n)> sum_values;
};

struct TrainOptions {
  std::string task;
  TransformerConfig config;             //!< per member; default_config(task, K)
  ModelKind kind = ModelKind::Transformer;
  int members = 1;                      //!< ensemble size (each a K = 1 model trained with loss none)
  LossKind loss = LossKind::None;
  LossWeights weights;
  int epochs = 125, batch = 1024;
  double lr = 3e-4, weight_decay = 1e-4, clip = 2.0;
  uint64_t seed = 0;
  double val_fraction = 0.2;            //!< 0: no validation (the toy); the last model is the best
  int val_every = 5;
  bool standardize = true;              //!< false: identity scalers (the toy)
  std::string checkpoint;               //!< written at each validation (and at the end); "" = none
  std::string best_out;                 //!< the best model, written when it changes; "" = none
  std::string resume;                   //!< a checkpoint to continue from
  int stop_after_epochs = -1;           //!< stop after this many epochs in this call, as if interrupted
  //! > 0: a graceful stop for runs that span several sessions of a time-limited machine: after an
  //! epoch, if this call's elapsed time plus that epoch's duration would pass the limit, a checkpoint
  //! of the epoch reached is written and training returns (TrainResult::complete false); --resume
  //! continues from it to the bits of an uninterrupted run.
  double time_limit_s = 0;
  //! Polled after each epoch: true stops training as the time limit does (checkpoint, not complete).
  std::function<bool()> stop_requested;
  std::function<void(const EpochReport&)> progress;
  DataParallel data_parallel;
  Backend backend = Backend::Cpu;        //!< Cuda: the engine cuda/nn/train_device.cu installs (set_cuda_train_engine)
};

struct TrainResult {
  Model best, last;
  std::vector<EpochReport> history;     //!< this call's epochs
  int epochs_done = 0;
  bool complete = false;                //!< epochs_done == options.epochs
  double samples_per_s = 0;             //!< over this call
};

//! The reference's learning rate per task (§4; toy 3e-4).
double default_learning_rate(const std::string& task);

TrainResult train_model(const io::Dataset& data, const TrainOptions& options);

}  // namespace miso::nn
