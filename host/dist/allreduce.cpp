// make_mpi_allreduce and data_parallel (allreduce.hpp); without NCCL, make_nccl_allreduce says so.
#include "host/dist/allreduce.hpp"

namespace miso::dist {

namespace {

class MpiAllReduce final : public GradientAllReduce {
 public:
  explicit MpiAllReduce(const Communicator& comm) : comm_(comm) {}
  void sum(float* grads, int64_t n) override { comm_.sum(grads, n); }
  std::string name() const override { return "mpi"; }

 private:
  Communicator comm_;
};

}  // namespace

std::unique_ptr<GradientAllReduce> make_mpi_allreduce(const Communicator& comm) {
  return std::make_unique<MpiAllReduce>(comm);
}

#if !defined(MISO_HAVE_NCCL)
std::unique_ptr<GradientAllReduce> make_nccl_allreduce(const Communicator&) {
  throw Error("this miso was built without NCCL (it needs MPI, CUDA's nccl.h and libnccl, and MISO_CUDA not OFF); "
              "use the MPI gradient sum");
}
#endif

nn::DataParallel data_parallel(const Communicator& comm, GradientAllReduce& grads) {
  nn::DataParallel dp;
  dp.rank = comm.rank();
  dp.size = comm.size();
  dp.sum_gradients = [&grads](float* g, int64_t n) { grads.sum(g, n); };
  dp.sum_values = [comm](double* v, int64_t n) { comm.sum(v, n); };
  return dp;
}

}  // namespace miso::dist
