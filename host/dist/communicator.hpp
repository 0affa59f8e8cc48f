// The ranks miso runs on: MPI_COMM_WORLD when the process was started by an MPI launcher (mpirun,
// srun) and miso was built with MPI, else one rank. Everything here is collective (every rank calls
// it, in the same order) except rank()/size()/root(). MPI is initialized on the first world() call
// and finalized at exit; a plain `miso ...` never touches MPI, so it behaves exactly as without it.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "miso/error.hpp"

namespace miso::dist {

//! Thrown on every rank at once by Communicator::check: all ranks leave together, so each can exit
//! normally (MPI is finalized) instead of aborting the job.
class CollectiveError : public Error {
 public:
  using Error::Error;
};

class Communicator {
 public:
  //! The world: MPI_COMM_WORLD under an MPI launcher, else one rank. Throws miso::Error when
  //! started as one of several ranks by a launcher but built without MPI (each rank would do the
  //! whole job and write the same files).
  static const Communicator& world();
  //! One rank, no MPI (tests, and the world of a plain run).
  static Communicator serial() { return Communicator(0, 1, false); }

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }
  bool uses_mpi() const { return mpi_; }

  //! Waits for every rank, sleeping rather than spinning a core while it waits.
  void barrier() const;
  //! v (n) = the elementwise sum of every rank's v, on every rank (MPI_Allreduce).
  void sum(float* v, int64_t n) const;
  void sum(double* v, int64_t n) const;
  //! On rank 0: every rank's string, in rank order; on the other ranks: empty.
  std::vector<std::string> gather(const std::string& mine) const;
  //! Rank 0's string on every rank.
  std::string broadcast(const std::string& from_root) const;
  //! Call on every rank after local work with "" or what went wrong there (waits like barrier()). If
  //! any rank failed, throws CollectiveError on every rank naming each failed rank and its message.
  void check(const std::string& local_error) const;
  //! Ends every rank of the job with this exit code (MPI_Abort), or the process when serial.
  [[noreturn]] void abort(int code) const;

 private:
  Communicator(int rank, int size, bool mpi) : rank_(rank), size_(size), mpi_(mpi) {}
  int rank_, size_;
  bool mpi_;
};

//! Runs a command's body on this rank. One rank: body() as is. Several: a CollectiveError (every
//! rank has it) passes through on rank 0 and is exit code 2 on the others, while any other exception
//! is printed with the rank and ends the whole job (MPI_Abort), since the other ranks may be waiting
//! for this one in a collective.
int run_ranked(const Communicator& comm, const std::function<int()>& body);

//! Runs `work` on this rank, then check(): a failure on any rank is a CollectiveError on all of them.
//! One rank: work() as is.
void run_checked(const Communicator& comm, const std::function<void()>& work);

}  // namespace miso::dist
