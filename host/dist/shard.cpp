// block_of / shard_path (shard.hpp).
#include "host/dist/shard.hpp"

#include "miso/error.hpp"

namespace miso::dist {

Block block_of(std::uint64_t begin, std::uint64_t end, int rank, int ranks, std::uint64_t granularity) {
  MISO_CHECK(ranks >= 1 && rank >= 0 && rank < ranks, "shard: rank ", rank, " of ", ranks, " ranks");
  MISO_CHECK(end >= begin, "shard: range [", begin, ", ", end, ") is reversed");
  MISO_CHECK(granularity >= 1, "shard: granularity must be >= 1");
  const std::uint64_t n = end - begin, g = granularity;
  // Groups of g items; 128-bit products, since groups * rank may not fit 64 bits for ranges near 2^64.
  const unsigned __int128 groups = n / g + (n % g != 0);
  auto edge = [&](int r) {
    const unsigned __int128 first_item = groups * static_cast<unsigned>(r) / static_cast<unsigned>(ranks) * g;
    return begin + static_cast<std::uint64_t>(first_item < n ? first_item : n);
  };
  return Block{edge(rank), edge(rank + 1)};
}

std::string shard_path(const std::string& out, int rank, int ranks) {
  return out + ".rank" + std::to_string(rank) + "-of-" + std::to_string(ranks);
}

}  // namespace miso::dist
