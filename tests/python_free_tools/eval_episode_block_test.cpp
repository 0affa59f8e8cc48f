// `miso eval --episode-block N` (the paper-scale script's bound on one-off memory): the episodes are
// evaluated in consecutive blocks and merged, and the report is the same bytes as one block, in both
// settings and both modes, for a block size (3) that does not divide the 9 episodes (one-off blocks are
// rounded to whole groups of 4 episodes by eval_block, where the instances keep one process's alignment).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <unistd.h>

namespace {

std::string tmp(const std::string& n) { return ::testing::TempDir() + "/eval_block_" + std::to_string(::getpid()) + "_" + n; }

std::string read(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int run(const std::string& args, std::string* log_text) {
  const std::string log = tmp("log.txt");
  const int rc = std::system((std::string(MISO_BIN) + " eval " + args + " > " + log + " 2>&1").c_str());
  *log_text = read(log);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(EvalEpisodeBlock, BlocksMergeToTheSameReport) {
  const std::string methods = "warm-start,warm-start-perturb,regression,ensemble,miso-wta,miso-wta-star,oracle";
  for (const std::string setting : {"one-off", "sequential"})
    for (const std::string mode : {"single", "multiple"}) {
      const std::string common = "--task cartpole --setting " + setting + " --mode " + mode + " --methods " + methods +
                                 " --K 8 --episodes 9 --json ";
      std::string log;
      ASSERT_EQ(run(common + tmp("whole.json"), &log), 0) << log;
      ASSERT_EQ(run(common + tmp("blocks.json") + " --episode-block 3", &log), 0) << log;
      EXPECT_NE(log.find("episode block 3 of 3"), std::string::npos) << log;
      const std::string whole = read(tmp("whole.json")), blocks = read(tmp("blocks.json"));
      ASSERT_FALSE(whole.empty());
      EXPECT_EQ(whole, blocks) << setting << " " << mode;
    }
}

}  // namespace
