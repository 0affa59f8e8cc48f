// `miso datagen` over MPI ranks: rank r generates the r-th contiguous block of the seed range
// (shard.hpp) with the ordinary run_datagen into its own shard file, resumable like any run (rerun
// with the same number of ranks: the blocks, and so the shard names, depend on it); once every shard
// is complete, rank 0 merges them in seed order into OUT (written to a temporary file, then renamed)
// and removes them. Rank 0 reads the shards back, so every rank must see OUT's directory. The merged file has the same bytes as one process's, since every
// episode's rows depend only on its seed (miso/datagen.hpp).
#pragma once

#include "host/dist/communicator.hpp"
#include "miso/datagen.hpp"

namespace miso::dist {

//! Collective. One rank: run_datagen(options). Returns on every rank whether OUT is complete (false
//! when a shard stopped early through stop_after_chunks). A failure on any rank, or in the merge, is
//! a CollectiveError on every rank, and OUT is then not written.
bool run_datagen_sharded(const DatagenOptions& options, const Communicator& comm);

}  // namespace miso::dist
