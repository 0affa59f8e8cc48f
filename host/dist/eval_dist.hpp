// `miso eval` over MPI ranks: rank r evaluates the r-th contiguous block of the test episodes
// (shard.hpp); rank 0 gathers the blocks' rows and merges them into the rows one process gives:
// per-instance (one-off) or per-episode (sequential) values in episode order, mean and SE over all of
// them, and the shares from the summed counts. Every value depends only on its episode's seed, so the
// merged report equals one process's, with one care for the one-off setting: a block's instances go
// through one batched Transformer forward, whose float rounding for an instance depends on where it
// sits in the batch modulo the SIMD width (Eigen peels unaligned rows up to an aligned address, e.g.
// in the attention's T x T blocks). One-off blocks therefore start at an instance offset that is a
// multiple of 8 (32 bytes of floats), which keeps every per-instance buffer aligned as in one process.
#pragma once

#include <vector>

#include "host/dist/communicator.hpp"
#include "miso/evaluate.hpp"

namespace miso::dist {

//! Collective. One rank: run_eval(options). Several: rank 0 returns the merged report of all episodes,
//! the other ranks their own block's (empty rows when the block is empty). A failure on any rank is a
//! CollectiveError on every rank.
EvalReport run_eval_sharded(const EvalOptions& options, const Communicator& comm);

//! Rank r's part of the episodes of `options` (first_seed, episodes; 0 episodes when its block is empty).
EvalOptions eval_block(const EvalOptions& options, int rank, int ranks);

//! The report of `whole` from reports of consecutive episode blocks, in episode order (blocks may be
//! empty: no rows). Throws miso::Error when the blocks do not add up to whole.episodes or their rows
//! disagree (methods, K).
EvalReport merge_eval_reports(const EvalOptions& whole, const std::vector<EvalReport>& blocks);

//! A report's rows back from EvalReport::to_json (for sending between ranks); options from `options`.
EvalReport eval_report_from_json(const nlohmann::json& j, const EvalOptions& options);

}  // namespace miso::dist
