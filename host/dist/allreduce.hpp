// Gradient sums for data-parallel training: one interface, an MPI implementation (MPI_Allreduce on
// host memory, for CPU ranks) and an NCCL one (ncclAllReduce on the GPU of each rank, in
// cuda/dist/nccl_allreduce.cpp; built only with MISO_HAVE_NCCL). Both sum in place over every rank of the world; the float sum's order is the
// library's, so results equal one rank's up to float reduction order.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "host/dist/communicator.hpp"
#include "host/nn/trainer.hpp"

namespace miso::dist {

class GradientAllReduce {
 public:
  virtual ~GradientAllReduce() = default;
  //! grads (n), host memory: the elementwise sum over all ranks, on every rank. Collective.
  virtual void sum(float* grads, int64_t n) = 0;
  virtual std::string name() const = 0;
};

//! MPI_Allreduce over the communicator's ranks (one rank: nothing to do).
std::unique_ptr<GradientAllReduce> make_mpi_allreduce(const Communicator& comm);

//! NCCL over one GPU per rank (device = local rank modulo the visible GPUs), its communicator set up
//! through `comm` (rank 0's ncclUniqueId is broadcast over MPI). Throws miso::Error when this build
//! has no NCCL (MISO_HAVE_NCCL unset) or no GPU is visible.
std::unique_ptr<GradientAllReduce> make_nccl_allreduce(const Communicator& comm);

//! The trainer's data-parallel hooks for rank comm.rank() of comm.size(): gradients through `grads`
//! (kept alive by the caller), loss sums over MPI.
nn::DataParallel data_parallel(const Communicator& comm, GradientAllReduce& grads);

}  // namespace miso::dist
