// The flags of `miso train`, shared with `miso train-jobs` (one job = one line of train flags): their
// definitions, their translation into nn::TrainOptions with the task's defaults, and the progress line.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>

#include "host/nn/trainer.hpp"

namespace miso::tools {

//! Flags whose default depends on the task are std::optional: unset means "the task's default", a
//! state no typed value (-1, nan) can reach; every given value is range-checked by train_options_from.
struct TrainFlags {
  std::string task, data, loss = "none", out, resume, checkpoint, allreduce = "mpi", backend = "cpu";
  int K = 32, epochs = 125, batch = 1024, val_every = 5;
  std::optional<int> ensemble, stop_after, layers, heads, width;
  std::optional<double> state_weight, ctrl_weight, pd_weight, lr, dropout;
  double weight_decay = 1e-4, clip = 2.0, val_fraction = 0.2, time_limit_min = 0;
  uint64_t seed = 0;
  bool quiet = false;
};

//! Adds every `miso train` option to `app`, writing into `f` (which must outlive the parse).
void add_train_flags(CLI::App& app, TrainFlags& f);
//! The TrainOptions the flags ask for (task defaults for what they leave unset; no data parallelism,
//! no progress callback). Every flag's range is checked here, in one place: throws miso::Error naming
//! the flag when a value is invalid.
nn::TrainOptions train_options_from(const TrainFlags& f);
//! OUT.safetensors -> OUT.ckpt.safetensors (the default --checkpoint).
std::string default_checkpoint(const std::string& out);
//! One progress line per epoch ("epoch 3/125  ... samples/s  train ...  val ...  ETA ...").
void print_epoch(std::FILE* to, const nn::EpochReport& r);

}  // namespace miso::tools
