// The flags of `miso train`, shared with `miso train-jobs` (one job = one line of train flags): their
// definitions, their translation into nn::TrainOptions with the task's defaults, and the progress line.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <cstdio>
#include <string>

#include "host/nn/trainer.hpp"

namespace miso::tools {

struct TrainFlags {
  std::string task, data, loss = "none", out, resume, checkpoint, allreduce = "mpi", backend = "cpu";
  int K = 32, epochs = 125, batch = 1024, ensemble = 0, val_every = 5, stop_after = -1;
  int layers = -1, heads = -1, width = -1;
  double state_weight = NAN, ctrl_weight = NAN, pd_weight = NAN, lr = NAN, dropout = NAN, weight_decay = 1e-4, clip = 2.0;
  double val_fraction = 0.2, time_limit_min = 0;
  uint64_t seed = 0;
  bool quiet = false;
};

//! Adds every `miso train` option to `app`, writing into `f` (which must outlive the parse).
void add_train_flags(CLI::App& app, TrainFlags& f);
//! The TrainOptions the flags ask for (task defaults for what they leave unset; no data parallelism,
//! no progress callback). Throws miso::Error naming the flag when a value is invalid.
nn::TrainOptions train_options_from(const TrainFlags& f);
//! OUT.safetensors -> OUT.ckpt.safetensors (the default --checkpoint).
std::string default_checkpoint(const std::string& out);
//! One progress line per epoch ("epoch 3/125  ... samples/s  train ...  val ...  ETA ...").
void print_epoch(std::FILE* to, const nn::EpochReport& r);

}  // namespace miso::tools
