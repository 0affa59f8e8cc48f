// Shard planning and the one-rank communicator: blocks cover a range in order with sizes within one,
// and a one-rank run is the plain run (errors keep their type).
#include <gtest/gtest.h>

#include <limits>

#include "host/dist/communicator.hpp"
#include "host/dist/shard.hpp"

namespace miso::dist {
namespace {

TEST(BlockOf, CoversTheRangeInOrderWithSizesWithinOne) {
  for (std::uint64_t n : {0ull, 1ull, 2ull, 5ull, 7ull, 64ull, 1001ull})
    for (int R : {1, 2, 3, 4, 8}) {
      std::uint64_t next = 10, lo = n, hi = 0;
      for (int r = 0; r < R; ++r) {
        const Block b = block_of(10, 10 + n, r, R);
        EXPECT_EQ(b.begin, next) << "n " << n << " R " << R << " r " << r;
        EXPECT_LE(b.begin, b.end);
        next = b.end;
        lo = std::min(lo, b.size());
        hi = std::max(hi, b.size());
      }
      EXPECT_EQ(next, 10 + n) << "n " << n << " R " << R;
      EXPECT_LE(hi - lo, 1u) << "n " << n << " R " << R;
    }
}

TEST(BlockOf, FewerItemsThanRanksLeavesSomeBlocksEmpty) {
  int empty = 0;
  for (int r = 0; r < 4; ++r) empty += block_of(0, 3, r, 4).empty();
  EXPECT_EQ(empty, 1);
  EXPECT_EQ(block_of(0, 3, 0, 4).size(), 0u);  // the remainder goes to the later ranks
}

TEST(BlockOf, WithAGranularityBlocksStartAtItsMultiples) {
  for (std::uint64_t n : {1ull, 5ull, 9ull, 40ull, 41ull})
    for (int R : {1, 2, 3, 5}) {
      std::uint64_t next = 100;
      for (int r = 0; r < R; ++r) {
        const Block b = block_of(100, 100 + n, r, R, 4);
        EXPECT_EQ(b.begin, next);
        EXPECT_TRUE((b.begin - 100) % 4 == 0 || b.empty()) << "n " << n << " R " << R << " r " << r;
        next = b.end;
      }
      EXPECT_EQ(next, 100 + n);
    }
  EXPECT_EQ(block_of(0, 10, 0, 2, 4).size(), 4u);  // groups {0..3}, {4..7}, {8, 9}: 1 and 2 of them
  EXPECT_EQ(block_of(0, 10, 1, 2, 4).size(), 6u);
  EXPECT_THROW(block_of(0, 10, 0, 2, 0), Error);
}

TEST(BlockOf, RangesNearTheTopOfUint64DoNotOverflow) {
  const std::uint64_t top = std::numeric_limits<std::uint64_t>::max();
  const Block b = block_of(0, top, 1, 2);
  EXPECT_EQ(b.begin, top / 2);
  EXPECT_EQ(b.end, top);
}

TEST(BlockOf, BadRankOrRangeIsAnError) {
  EXPECT_THROW(block_of(0, 4, 2, 2), Error);
  EXPECT_THROW(block_of(0, 4, -1, 2), Error);
  EXPECT_THROW(block_of(0, 4, 0, 0), Error);
  EXPECT_THROW(block_of(5, 4, 0, 1), Error);
}

TEST(ShardPath, NamesRankAndRankCount) { EXPECT_EQ(shard_path("d.safetensors", 1, 4), "d.safetensors.rank1-of-4"); }

TEST(SerialCommunicator, IsOneRankAndKeepsErrorsAsTheyAre) {
  const Communicator c = Communicator::serial();
  EXPECT_EQ(c.size(), 1);
  EXPECT_TRUE(c.root());
  float v[2] = {1.5f, -2.f};
  c.sum(v, 2);
  EXPECT_EQ(v[0], 1.5f);
  EXPECT_EQ(c.gather("x"), std::vector<std::string>{"x"});
  EXPECT_EQ(c.broadcast("y"), "y");
  EXPECT_NO_THROW(c.check(""));
  EXPECT_THROW(c.check("bad"), CollectiveError);
  EXPECT_THROW(run_checked(c, [] { throw std::out_of_range("plain"); }), std::out_of_range);
  EXPECT_EQ(run_ranked(c, [] { return 7; }), 7);
}

TEST(WorldCommunicator, WithoutALauncherIsOneRank) {
  if (std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK")) GTEST_SKIP() << "under mpirun";
  EXPECT_EQ(Communicator::world().size(), 1);
  EXPECT_FALSE(Communicator::world().uses_mpi());
}

}  // namespace
}  // namespace miso::dist
