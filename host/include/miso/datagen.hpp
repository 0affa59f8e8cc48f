// Data generation (spec/reference.md §5): pass 1 runs closed-loop warm-start episodes with the
// online optimizer and logs every step's problem and warm start; pass 2 re-solves each logged
// instance with the oracle optimizer from the same warm start. The result is a dataset file
// (host/io/dataset.hpp). Work goes in chunks of episodes; after each chunk the partial dataset is
// saved atomically with the options it was made with (one file, OUT.partial), so an interrupted run
// resumes from its last chunk with nothing lost or repeated.
#pragma once

#include <cstdint>
#include <string>

#include "miso/options.hpp"
#include "miso/solve.hpp"

namespace miso {

struct DatagenOptions {
  std::string task = "cartpole";
  std::uint64_t seed_begin = 0, seed_end = 0;  //!< episodes with seeds [seed_begin, seed_end)
  int steps = 0;                               //!< per episode; 0: default_episode_steps(task)
  SolverOptions online;                        //!< pass 1 (closed loop)
  SolverOptions oracle;                        //!< pass 2 (relabelling)
  Backend backend = Backend::Cpu;              //!< where both passes solve (CUDA labels agree with the CPU's within cuda/README.md's tolerance, not bit for bit)
  std::string out;                             //!< dataset path; the checkpoint OUT.partial while running
  int chunk_episodes = 16;                     //!< episodes between checkpoints
  int stop_after_chunks = 0;                   //!< > 0: stop (as if interrupted) after this many chunks
  bool progress = true;
};

//! Episode seeds end at most here (the dataset stores them as int64).
constexpr std::uint64_t kMaxDatagenSeedEnd = std::uint64_t(1) << 63;

//! Paper defaults for a task: its optimizer at the online and oracle presets.
DatagenOptions default_datagen_options(const std::string& task);

//! What a run_datagen call did (the instances it generated; a resumed run's earlier ones not counted).
struct DatagenReport {
  int64_t generated = 0;
  int64_t oracle_no_progress = 0;  //!< instances whose oracle cost is not below the warm start's
};

//! Runs (or resumes) data generation; returns true when the dataset at `out` is complete. With
//! progress on, a note on stderr when the oracle lowered the cost on fewer than half of the instances
//! (their labels are then the warm starts: right if those were optimal, else the oracle's budget is
//! too small for the task).
bool run_datagen(const DatagenOptions& options, DatagenReport* report = nullptr);

//! Concatenates shard files (same task, disjoint episode seeds) into `out`, ordered by seed.
void merge_datasets(const std::vector<std::string>& shards, const std::string& out);

}  // namespace miso
