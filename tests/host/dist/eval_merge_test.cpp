// The eval merge in one process: the blocks the planner gives 2 and 3 ranks (one of them empty) merge
// into exactly the report of one run over all episodes (the JSON compares equal), in both settings,
// with the bundled Transformer among the methods; bad blocks are refused.
#include <gtest/gtest.h>

#include "host/dist/eval_dist.hpp"
#include "miso/solve.hpp"

namespace miso::dist {
namespace {

EvalOptions options(Setting s, int episodes, std::uint64_t first_seed) {
  EvalOptions o;
  o.task = "cartpole";
  o.setting = s;
  o.mode = Mode::Multiple;
  // Bundled models (K = 4 file): the model methods' batched forward must not depend on the block size.
  o.methods = {"warm-start", "warm-start-perturb", "miso-wta", "miso-wta-star", "oracle"};
  o.K = 4;
  o.models_dir = MISO_BUNDLED_MODELS_DIR;
  o.episodes = episodes;
  o.first_seed = first_seed;
  o.steps = 5;  // one-off blocks then start at multiples of 8 episodes (40 instances)
  o.online = online_preset(o.task, default_optimizer(o.task));
  o.oracle = oracle_preset(o.task, default_optimizer(o.task));
  o.progress = false;
  return o;
}

class EvalMerge : public ::testing::TestWithParam<Setting> {};

TEST_P(EvalMerge, BlocksMergeToTheWholeRun) {
  const Setting s = GetParam();
  const EvalOptions all = options(s, 17, 1000000);
  const std::string whole = run_eval(all).to_json().dump();
  for (int R : {2, 3, 6}) {
    std::vector<EvalReport> blocks;
    for (int r = 0; r < R; ++r) {
      const EvalOptions part = eval_block(all, r, R);
      EvalReport b;
      b.options = part;
      // Through JSON, as between ranks.
      if (part.episodes > 0) b = eval_report_from_json(nlohmann::json::parse(run_eval(part).to_json().dump()), part);
      blocks.push_back(b);
    }
    EXPECT_EQ(merge_eval_reports(all, blocks).to_json().dump(), whole) << R << " ranks";
    // The test can fail: the last block's own rows differ from the whole's.
    EXPECT_NE(blocks.back().to_json()["rows"].dump(), nlohmann::json::parse(whole)["rows"].dump());
  }
}

TEST_P(EvalMerge, MissingOrDisorderedBlocksAreRefused) {
  const Setting s = GetParam();
  const EvalReport a = run_eval(options(s, 1, 1000000)), b = run_eval(options(s, 1, 1000001));
  EXPECT_THROW(merge_eval_reports(options(s, 2, 1000000), {b, a}), Error);   // out of order
  EXPECT_THROW(merge_eval_reports(options(s, 3, 1000000), {a, b}), Error);   // an episode missing
  EXPECT_NO_THROW(merge_eval_reports(options(s, 2, 1000000), {a, b}));
}

INSTANTIATE_TEST_SUITE_P(Settings, EvalMerge, ::testing::Values(Setting::OneOff, Setting::Sequential),
                         [](const auto& info) { return info.param == Setting::OneOff ? "OneOff" : "Sequential"; });

}  // namespace
}  // namespace miso::dist
