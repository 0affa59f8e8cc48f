// run_eval_sharded, merge_eval_reports, eval_report_from_json (eval_dist.hpp).
#include "host/dist/eval_dist.hpp"

#include <cmath>
#include <numeric>

#include "host/dist/shard.hpp"
#include "miso/sequential.hpp"

namespace miso::dist {

namespace {

// Selections behind a row's shares: one per instance (one-off) or per step of every episode (sequential).
long long selections(const EvalOptions& o, int episodes) {
  const int steps = o.steps > 0 ? o.steps : default_episode_steps(o.task);
  return static_cast<long long>(episodes) * steps;
}

// A share back to its count: share = count / n was rounded once, so count = round(share n) exactly.
long long count_of(double share, long long n) { return std::llround(share * static_cast<double>(n)); }

// Episodes per block boundary step: one-off blocks start at instance offsets that are multiples of 8
// (see eval_dist.hpp); sequential steps solve and predict one instance at a time.
std::uint64_t episode_granularity(const EvalOptions& o) {
  if (o.setting == Setting::Sequential) return 1;
  const int steps = o.steps > 0 ? o.steps : default_episode_steps(o.task);
  return static_cast<std::uint64_t>(8 / std::gcd(steps, 8));
}

}  // namespace

EvalOptions eval_block(const EvalOptions& o, int rank, int ranks) {
  const Block b = block_of(o.first_seed, o.first_seed + static_cast<std::uint64_t>(o.episodes), rank, ranks, episode_granularity(o));
  EvalOptions part = o;
  part.first_seed = b.begin;
  part.episodes = static_cast<int>(b.size());
  return part;
}

EvalReport eval_report_from_json(const nlohmann::json& j, const EvalOptions& options) {
  EvalReport r;
  r.options = options;
  r.options.episodes = j.at("episodes").get<int>();
  r.options.first_seed = j.at("first_seed").get<std::uint64_t>();
  for (const auto& row : j.at("rows")) {
    EvalRow e;
    e.method = row.at("method").get<std::string>();
    e.K = row.at("K").get<int>();
    e.mean = row.at("mean").get<double>();
    e.se = row.at("se").get<double>();
    e.n = row.at("n").get<int>();
    e.share_not_worse_than_warm_start = row.at("share_not_worse_than_warm_start").get<double>();
    e.argmin_frequency = row.at("argmin_frequency").get<std::vector<double>>();
    e.values = row.at("values").get<std::vector<double>>();
    r.rows.push_back(std::move(e));
  }
  return r;
}

EvalReport merge_eval_reports(const EvalOptions& whole, const std::vector<EvalReport>& blocks) {
  EvalReport out;
  out.options = whole;
  int episodes = 0;
  const EvalReport* first = nullptr;
  for (const auto& b : blocks) {
    if (b.rows.empty()) continue;
    MISO_CHECK(b.options.first_seed == whole.first_seed + static_cast<std::uint64_t>(episodes), "eval merge: a block starts at episode seed ",
               b.options.first_seed, ", expected ", whole.first_seed + static_cast<std::uint64_t>(episodes), " (blocks out of order or missing)");
    episodes += b.options.episodes;
    if (!first) first = &b;
    MISO_CHECK(b.rows.size() == first->rows.size(), "eval merge: blocks have ", b.rows.size(), " and ", first->rows.size(), " rows");
  }
  MISO_CHECK(episodes == whole.episodes, "eval merge: the blocks hold ", episodes, " episodes, expected ", whole.episodes);
  const long long n_all = selections(whole, whole.episodes);
  for (size_t i = 0; first && i < first->rows.size(); ++i) {
    const EvalRow& f = first->rows[i];
    EvalRow row;
    row.method = f.method;
    row.K = f.K;
    long long not_worse = 0;
    std::vector<long long> counts(f.argmin_frequency.size(), 0);
    for (const auto& b : blocks) {
      if (b.rows.empty()) continue;
      const EvalRow& r = b.rows[i];
      MISO_CHECK(r.method == f.method && r.K == f.K && r.argmin_frequency.size() == f.argmin_frequency.size(),
                 "eval merge: row ", i, " is ", r.method, " (K ", r.K, ") in one block and ", f.method, " (K ", f.K, ") in another");
      const long long n = selections(whole, b.options.episodes);
      MISO_CHECK(r.n == (whole.setting == Setting::OneOff ? n : b.options.episodes), "eval merge: row ", r.method, " has n = ", r.n,
                 " for a block of ", b.options.episodes, " episodes");
      not_worse += count_of(r.share_not_worse_than_warm_start, n);
      for (size_t k = 0; k < counts.size(); ++k) counts[k] += count_of(r.argmin_frequency[k], n);
      row.values.insert(row.values.end(), r.values.begin(), r.values.end());
    }
    // As run_eval's own rows: mean and SE over all values, shares of all selections.
    mean_and_se(row.values, &row.mean, &row.se);
    row.n = static_cast<int>(row.values.size());
    row.share_not_worse_than_warm_start = n_all > 0 ? double(not_worse) / double(n_all) : 0.0;
    for (long long c : counts) row.argmin_frequency.push_back(n_all > 0 ? double(c) / double(n_all) : 0.0);
    out.rows.push_back(std::move(row));
  }
  return out;
}

EvalReport run_eval_sharded(const EvalOptions& o, const Communicator& comm) {
  if (comm.size() == 1) return run_eval(o);
  MISO_CHECK(o.episodes >= 1, "eval: episodes must be >= 1 (got ", o.episodes, ")");
  EvalReport mine;
  mine.options = o;
  run_checked(comm, [&] {
    EvalOptions part = eval_block(o, comm.rank(), comm.size());
    part.progress = o.progress && comm.root();
    mine.options = part;
    if (part.episodes > 0) mine = run_eval(part);
  });
  const std::vector<std::string> parts = comm.gather(mine.rows.empty() ? std::string() : mine.to_json().dump());
  EvalReport merged;
  run_checked(comm, [&] {
    if (!comm.root()) return;
    std::vector<EvalReport> blocks;
    for (const auto& p : parts) blocks.push_back(p.empty() ? EvalReport{} : eval_report_from_json(nlohmann::json::parse(p), o));
    merged = merge_eval_reports(o, blocks);
  });
  return comm.root() ? merged : mine;
}

}  // namespace miso::dist
