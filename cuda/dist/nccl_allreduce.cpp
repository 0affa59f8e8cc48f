// make_nccl_allreduce (host/dist/allreduce.hpp): one GPU per rank, an NCCL communicator over all
// ranks whose unique id rank 0 makes and broadcasts over MPI. The CPU trainer's gradients live in
// host memory, so each sum stages them through one device buffer (allocated once, grown when
// needed). Compiled by g++ against CUDA's runtime API and NCCL headers only (no kernels), into
// miso_dist, where the CUDA backend is built and MPI and NCCL are found (cuda/CMakeLists.txt).
#include <cuda_runtime_api.h>
#include <nccl.h>

#include <cstdlib>
#include <cstring>

#include "host/dist/allreduce.hpp"

namespace miso::dist {

namespace {

void cuda_check(cudaError_t rc, const char* what) {
  MISO_CHECK(rc == cudaSuccess, "CUDA: ", what, " failed: ", cudaGetErrorString(rc));
}
void nccl_check(ncclResult_t rc, const char* what) {
  MISO_CHECK(rc == ncclSuccess, "NCCL: ", what, " failed: ", ncclGetErrorString(rc));
}

// The rank's index among the ranks of its node, from the launcher (OpenMPI, MPICH, Slurm); else the world rank.
int local_rank(const Communicator& comm) {
  for (const char* var : {"OMPI_COMM_WORLD_LOCAL_RANK", "MPI_LOCALRANKID", "SLURM_LOCALID"})
    if (const char* s = std::getenv(var)) return std::atoi(s);
  return comm.rank();
}

class NcclAllReduce final : public GradientAllReduce {
 public:
  explicit NcclAllReduce(const Communicator& comm) {
    int devices = 0;
    cuda_check(cudaGetDeviceCount(&devices), "cudaGetDeviceCount");
    MISO_CHECK(devices > 0, "NCCL gradient sum: no GPU is visible on rank ", comm.rank());
    device_ = local_rank(comm) % devices;
    cuda_check(cudaSetDevice(device_), "cudaSetDevice");
    ncclUniqueId id;
    std::string bytes;
    if (comm.root()) {
      nccl_check(ncclGetUniqueId(&id), "ncclGetUniqueId");
      bytes.assign(reinterpret_cast<const char*>(&id), sizeof id);
    }
    bytes = comm.broadcast(bytes);
    MISO_CHECK(bytes.size() == sizeof id, "NCCL: the broadcast unique id has ", bytes.size(), " bytes");
    std::memcpy(&id, bytes.data(), sizeof id);
    nccl_check(ncclCommInitRank(&nccl_, comm.size(), id, comm.rank()), "ncclCommInitRank");
    cuda_check(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking), "cudaStreamCreate");
  }
  ~NcclAllReduce() override {
    if (d_buf_) cudaFree(d_buf_);
    if (stream_) cudaStreamDestroy(stream_);
    if (nccl_) ncclCommDestroy(nccl_);
  }
  NcclAllReduce(const NcclAllReduce&) = delete;
  NcclAllReduce& operator=(const NcclAllReduce&) = delete;

  void sum(float* grads, int64_t n) override {
    if (n <= 0) return;
    cuda_check(cudaSetDevice(device_), "cudaSetDevice");
    const size_t bytes = static_cast<size_t>(n) * sizeof(float);
    if (bytes > capacity_) {
      if (d_buf_) cuda_check(cudaFree(d_buf_), "cudaFree");
      d_buf_ = nullptr;
      cuda_check(cudaMalloc(&d_buf_, bytes), "cudaMalloc");
      capacity_ = bytes;
    }
    cuda_check(cudaMemcpyAsync(d_buf_, grads, bytes, cudaMemcpyHostToDevice, stream_), "cudaMemcpyAsync (to device)");
    nccl_check(ncclAllReduce(d_buf_, d_buf_, static_cast<size_t>(n), ncclFloat32, ncclSum, nccl_, stream_), "ncclAllReduce");
    cuda_check(cudaMemcpyAsync(grads, d_buf_, bytes, cudaMemcpyDeviceToHost, stream_), "cudaMemcpyAsync (to host)");
    cuda_check(cudaStreamSynchronize(stream_), "cudaStreamSynchronize");
  }
  std::string name() const override { return "nccl"; }

 private:
  int device_ = 0;
  ncclComm_t nccl_ = nullptr;
  cudaStream_t stream_ = nullptr;
  void* d_buf_ = nullptr;
  size_t capacity_ = 0;
};

}  // namespace

std::unique_ptr<GradientAllReduce> make_nccl_allreduce(const Communicator& comm) {
  return std::make_unique<NcclAllReduce>(comm);
}

}  // namespace miso::dist
