// run_datagen_sharded (datagen_dist.hpp).
#include "host/dist/datagen_dist.hpp"

#include <cstdio>
#include <vector>

#include "host/dist/shard.hpp"

namespace miso::dist {

bool run_datagen_sharded(const DatagenOptions& o, const Communicator& comm) {
  if (comm.size() == 1) return run_datagen(o);
  MISO_CHECK(o.seed_end > o.seed_begin, "datagen: the seed range [", o.seed_begin, ", ", o.seed_end, ") is empty");
  MISO_CHECK(!o.out.empty(), "datagen: no output path");
  const int R = comm.size();
  double done = 1;  // this rank's shard is complete (an empty block is)
  run_checked(comm, [&] {
    const Block mine = block_of(o.seed_begin, o.seed_end, comm.rank(), R);
    if (mine.empty()) return;
    DatagenOptions part = o;
    part.seed_begin = mine.begin;
    part.seed_end = mine.end;
    part.out = shard_path(o.out, comm.rank(), R);
    part.progress = o.progress && comm.root();  // one progress line (rank 0's block) instead of R interleaved ones
    done = run_datagen(part) ? 1 : 0;
  });
  double all_done[1] = {done};
  comm.sum(all_done, 1);
  if (all_done[0] < R) return false;  // some shard was stopped early: rerun to resume, nothing merged yet
  run_checked(comm, [&] {
    if (!comm.root()) return;
    std::vector<std::string> shards;
    for (int r = 0; r < R; ++r)
      if (!block_of(o.seed_begin, o.seed_end, r, R).empty()) shards.push_back(shard_path(o.out, r, R));
    merge_datasets(shards, o.out);
    for (const auto& s : shards) std::remove(s.c_str());
  });
  return true;
}

}  // namespace miso::dist
