// Shard planning: rank r of R takes the r-th contiguous block of a range, [lo + n r / R, lo + n (r+1) / R),
// a pure function of (range, r, R), so every rank computes every block without talking. Blocks differ
// in size by at most one and cover the range in order; a block is empty when n < R. With a granularity
// g, the same is done over groups of g items, so every block starts at a multiple of g from lo.
#pragma once

#include <cstdint>
#include <string>

namespace miso::dist {

struct Block {
  std::uint64_t begin = 0, end = 0;  //!< [begin, end)
  std::uint64_t size() const { return end - begin; }
  bool empty() const { return end == begin; }
};

//! Rank r's block of [begin, end) over `ranks` ranks, starting at begin + a multiple of `granularity`
//! (the last group may be short). Throws miso::Error on r outside [0, ranks) or granularity < 1.
Block block_of(std::uint64_t begin, std::uint64_t end, int rank, int ranks, std::uint64_t granularity = 1);

//! Where rank r of R writes its datagen shard of `out`: OUT.rank<r>-of-<R> (its own OUT.partial* beside).
std::string shard_path(const std::string& out, int rank, int ranks);

}  // namespace miso::dist
