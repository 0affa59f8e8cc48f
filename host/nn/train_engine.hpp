// Where the trainer's arithmetic runs. train_model (trainer.cpp) owns the schedule: split, shuffles,
// epochs, validation, checkpoints, resume. An engine owns one optimizer step and the validation
// forward + loss: CpuTrainEngine (trainer.cpp, Eigen/OpenMP) or the CUDA engine (cuda/nn/train_device.cu,
// cuBLAS + kernels), which the CUDA backend installs with set_cuda_train_engine() (host/ never includes
// cuda/). The model's parameters (Model::members) and AdamW moments live where the engine keeps
// them; sync_to_host() makes the host copies current before the trainer reads them.
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "host/io/dataset.hpp"
#include "host/nn/adamw.hpp"
#include "miso/nn/losses.hpp"
#include "host/nn/trainer.hpp"
#include "host/nn/transformer.hpp"

namespace miso::nn {

//! What an engine trains: references that outlive it. feats (n, src_len, src_dim): the network input
//! of every dataset instance; model.members / adam: the state to start from and to write back.
struct TrainEngineInputs {
  const io::Dataset& data;
  const std::vector<float>& feats;
  Model& model;
  std::vector<AdamWState>& adam;
  const TrainOptions& options;
};

class TrainEngine {
 public:
  virtual ~TrainEngine() = default;
  //! One AdamW step of member m on the batch order[begin, end), of which this rank computes the rows
  //! [lo, hi) (data parallel; lo == hi: none). Forward with the dropout masks of `dropout`, loss,
  //! backward, the ranks' gradient sum (options.data_parallel), global-norm clipping, AdamW (the
  //! step counter adam[m].step advances). Returns the loss of this rank's rows (zero when none).
  virtual LossTerms train_step(int m, const std::vector<int64_t>& order, size_t begin, size_t end, size_t lo, size_t hi,
                               const DropoutRng& dropout) = 0;
  //! Eval-mode loss of the whole model (every member, K concatenated) over idx, sample-weighted mean.
  virtual LossTerms validate(const std::vector<int64_t>& idx) = 0;
  //! Makes model.members and adam[*].m / .v current on the host.
  virtual void sync_to_host() = 0;
  virtual const char* name() const = 0;
};

std::unique_ptr<TrainEngine> make_cpu_train_engine(const TrainEngineInputs& in);

using TrainEngineFactory = std::function<std::unique_ptr<TrainEngine>(const TrainEngineInputs&)>;
//! The CUDA backend's hook (miso::cuda::register_backend()).
void set_cuda_train_engine(TrainEngineFactory factory);
bool has_cuda_train_engine();

}  // namespace miso::nn
