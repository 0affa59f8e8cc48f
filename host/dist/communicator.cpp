// Communicator (communicator.hpp): MPI calls behind MISO_HAVE_MPI, one rank without it.
#include "host/dist/communicator.hpp"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <thread>

#if defined(MISO_HAVE_MPI)
#include <mpi.h>
#endif

namespace miso::dist {

namespace {

// The launcher's rank count from its environment (OpenMPI, PMIx, MPICH/Slurm PMI); 0 when none.
int launcher_size() {
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE"})
    if (const char* s = std::getenv(var)) return std::atoi(s);
  if (std::getenv("PMIX_RANK") || std::getenv("PMI_RANK")) return 1;
  return 0;
}

#if defined(MISO_HAVE_MPI)
void mpi_check(int rc, const char* what) {
  if (rc == MPI_SUCCESS) return;
  char msg[MPI_MAX_ERROR_STRING];
  int len = 0;
  MPI_Error_string(rc, msg, &len);
  throw Error(std::string("MPI: ") + what + " failed: " + std::string(msg, static_cast<size_t>(len)));
}

void finalize_at_exit() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

// Waits for every rank without spinning: MPI's blocking collectives busy-poll, which on a machine with
// fewer free cores than ranks takes CPU from the ranks still working (a rank done with its shard would
// slow down the others, and the merge on rank 0). For the coarse waits only, not per training step.
void quiet_barrier() {
  MPI_Request req;
  mpi_check(MPI_Ibarrier(MPI_COMM_WORLD, &req), "MPI_Ibarrier");
  for (int done = 0;;) {
    mpi_check(MPI_Test(&req, &done, MPI_STATUS_IGNORE), "MPI_Test");
    if (done) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

// MPI counts are int: long buffers go in pieces.
template <class T>
void sum_in_place(T* v, int64_t n, MPI_Datatype type) {
  for (int64_t at = 0; at < n; at += INT_MAX / 2) {
    const int count = static_cast<int>(std::min<int64_t>(n - at, INT_MAX / 2));
    mpi_check(MPI_Allreduce(MPI_IN_PLACE, v + at, count, type, MPI_SUM, MPI_COMM_WORLD), "MPI_Allreduce");
  }
}
#endif

}  // namespace

const Communicator& Communicator::world() {
  static const Communicator w = [] {
    const int launched = launcher_size();
#if defined(MISO_HAVE_MPI)
    if (launched == 0) return Communicator(0, 1, false);
    int initialized = 0;
    MPI_Initialized(&initialized);
    if (!initialized) {
      int provided = 0;  // OpenMP threads compute; only the main thread calls MPI
      mpi_check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
      std::atexit(finalize_at_exit);
    }
    int rank = 0, size = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    return Communicator(rank, size, true);
#else
    MISO_CHECK(launched <= 1, "this miso was built without MPI (MISO_MPI=OFF or MPI not found) but was started as one of ",
               launched, " ranks by an MPI launcher: every rank would do the whole job and write the same files. "
               "Rebuild with MPI (libopenmpi-dev) or run without mpirun");
    return Communicator(0, 1, false);
#endif
  }();
  return w;
}

void Communicator::barrier() const {
#if defined(MISO_HAVE_MPI)
  if (mpi_) quiet_barrier();
#endif
}

void Communicator::sum(float* v, int64_t n) const {
#if defined(MISO_HAVE_MPI)
  if (mpi_ && size_ > 1) sum_in_place(v, n, MPI_FLOAT);
#else
  (void)v, (void)n;
#endif
}

void Communicator::sum(double* v, int64_t n) const {
#if defined(MISO_HAVE_MPI)
  if (mpi_ && size_ > 1) sum_in_place(v, n, MPI_DOUBLE);
#else
  (void)v, (void)n;
#endif
}

std::vector<std::string> Communicator::gather(const std::string& mine) const {
  if (!mpi_ || size_ == 1) return {mine};
#if defined(MISO_HAVE_MPI)
  MISO_CHECK(mine.size() < static_cast<size_t>(INT_MAX), "MPI gather: ", mine.size(), " bytes from rank ", rank_,
             " exceed one message");
  const int len = static_cast<int>(mine.size());
  std::vector<int> lens(root() ? size_ : 0), offsets(root() ? size_ : 0);
  mpi_check(MPI_Gather(&len, 1, MPI_INT, lens.data(), 1, MPI_INT, 0, MPI_COMM_WORLD), "MPI_Gather");
  std::string all;
  if (root()) {
    int64_t total = 0;
    for (int r = 0; r < size_; ++r) {
      offsets[r] = static_cast<int>(total);
      total += lens[r];
    }
    MISO_CHECK(total < INT_MAX, "MPI gather: ", total, " bytes in all exceed one message");
    all.resize(static_cast<size_t>(total));
  }
  mpi_check(MPI_Gatherv(mine.data(), len, MPI_CHAR, all.data(), lens.data(), offsets.data(), MPI_CHAR, 0, MPI_COMM_WORLD),
            "MPI_Gatherv");
  std::vector<std::string> out;
  for (int r = 0; r < static_cast<int>(lens.size()); ++r) out.push_back(all.substr(offsets[r], lens[r]));
  return out;
#else
  return {mine};
#endif
}

std::string Communicator::broadcast(const std::string& from_root) const {
  if (!mpi_ || size_ == 1) return from_root;
#if defined(MISO_HAVE_MPI)
  long long len = root() ? static_cast<long long>(from_root.size()) : 0;
  mpi_check(MPI_Bcast(&len, 1, MPI_LONG_LONG, 0, MPI_COMM_WORLD), "MPI_Bcast");
  MISO_CHECK(len < INT_MAX, "MPI broadcast: ", len, " bytes exceed one message");
  std::string s = root() ? from_root : std::string(static_cast<size_t>(len), '\0');
  mpi_check(MPI_Bcast(s.data(), static_cast<int>(len), MPI_CHAR, 0, MPI_COMM_WORLD), "MPI_Bcast");
  return s;
#else
  return from_root;
#endif
}

void Communicator::check(const std::string& local_error) const {
  if (!mpi_ || size_ == 1) {
    if (!local_error.empty()) throw CollectiveError(local_error);
    return;
  }
#if defined(MISO_HAVE_MPI)
  quiet_barrier();  // ranks reach this after unequal amounts of work
#endif
  const std::vector<std::string> errors = gather(local_error);
  std::string msg;
  for (size_t r = 0; r < errors.size(); ++r)
    if (!errors[r].empty()) msg += (msg.empty() ? "" : "; ") + std::string("rank ") + std::to_string(r) + " of " +
                                   std::to_string(size_) + ": " + errors[r];
  msg = broadcast(msg);
  if (!msg.empty()) throw CollectiveError(msg);
}

void Communicator::abort(int code) const {
#if defined(MISO_HAVE_MPI)
  if (mpi_) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::fflush(nullptr);
  std::_Exit(code);
}

int run_ranked(const Communicator& comm, const std::function<int()>& body) {
  if (comm.size() == 1) return body();
  try {
    return body();
  } catch (const CollectiveError&) {
    if (comm.root()) throw;  // printed once, by rank 0; every rank exits with the same code
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "miso: error on rank %d of %d: %s (ending every rank)\n", comm.rank(), comm.size(), e.what());
    std::fflush(stderr);
    comm.abort(2);
  }
}

void run_checked(const Communicator& comm, const std::function<void()>& work) {
  if (comm.size() == 1) return work();
  std::string error;
  try {
    work();
  } catch (const std::exception& e) {
    error = e.what();
    if (error.empty()) error = "unknown error";
  }
  comm.check(error);
}

}  // namespace miso::dist
