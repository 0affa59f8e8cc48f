// `miso datagen` (closed-loop warm-start pass, then oracle relabelling) and `miso datagen merge`.
// Under mpirun the seed range is split into one contiguous block per rank and rank 0 merges the
// blocks into --out (host/dist/datagen_dist.hpp): the same file as one process writes.
#include <cstdio>
#include <iostream>
#include <optional>

#include "command_registry.hpp"
#include "host/dist/datagen_dist.hpp"
#include "host/io/json_checked.hpp"
#include "miso/datagen.hpp"
#include "miso/error.hpp"
#include "backend_cli.hpp"
#include "solver_cli.hpp"

namespace {

struct DatagenFlags {
  std::string task, out, seed_range;
  std::optional<int> episodes, steps;  // steps unset: the task's episode length
  int chunk = 16;
  std::vector<std::string> shards;
  std::string merge_out;
  std::string backend = "cpu";
};

// "A:B" -> [A, B): digits only (std::stoull read "-1" as 2^64 - 1), B <= 2^63 (the dataset stores
// episode seeds as int64; near 2^64 the chunk arithmetic also wrapped around and never ended).
void parse_seed_range(const std::string& s, std::uint64_t* a, std::uint64_t* b) {
  const auto colon = s.find(':');
  MISO_CHECK(colon != std::string::npos, "--seed-range must be A:B (got '", s, "')");
  *a = miso::io::parse_unsigned(s.substr(0, colon), "--seed-range start");
  *b = miso::io::parse_unsigned(s.substr(colon + 1), "--seed-range end");
  MISO_CHECK(*b > *a, "--seed-range ", s, " is empty (need A < B)");
  MISO_CHECK(*b <= miso::kMaxDatagenSeedEnd, "--seed-range ", s, " goes past 2^63 = ", miso::kMaxDatagenSeedEnd,
             " (episode seeds are stored as int64)");
}

MISO_COMMAND(
    "datagen",
    "Generate a training dataset: closed-loop warm-start episodes with the online optimizer, then the oracle "
    "re-solves every logged instance from the same warm start. Resumable: rerun the same command after an "
    "interruption. Subcommand `merge` joins shards made with disjoint --seed-range. Under `mpirun -np N` each "
    "rank generates one contiguous block of the seeds and rank 0 merges them into --out (same bytes as one process).",
    [](CLI::App& sub) {
      auto f = std::make_shared<DatagenFlags>();
      sub.add_option("--task", f->task, ::miso::tools::task_option_help());
      sub.add_option("--episodes", f->episodes, "episodes with seeds 0..N-1 (or use --seed-range)");
      sub.add_option("--seed-range", f->seed_range, "episode seeds A:B, i.e. A..B-1 (shards use disjoint ranges)");
      sub.add_option("--steps", f->steps, "steps per episode (default: the task's episode length)");
      sub.add_option("--chunk", f->chunk, "episodes between checkpoints")->capture_default_str();
      sub.add_option("--out", f->out, "output dataset (.safetensors); its checkpoint OUT.partial while running");
      miso::tools::add_backend_flag(sub, f->backend);
      CLI::App* merge = sub.add_subcommand("merge", "Concatenate dataset shards (same task, disjoint seeds)");
      merge->add_option("--out", f->merge_out, "merged dataset")->required();
      merge->add_option("shards", f->shards, "shard files")->required();
      return [f, merge]() {
        const miso::dist::Communicator& comm = miso::dist::Communicator::world();
        if (merge->parsed()) {
          if (!comm.root()) return 0;  // one merge, not one per rank
          miso::merge_datasets(f->shards, f->merge_out);
          std::cout << "merged " << f->shards.size() << " shards into " << f->merge_out << "\n";
          return 0;
        }
        MISO_CHECK(!f->task.empty(), "datagen: --task is required");
        MISO_CHECK(!f->out.empty(), "datagen: --out is required");
        miso::DatagenOptions o = miso::default_datagen_options(f->task);
        MISO_CHECK(f->seed_range.empty() == f->episodes.has_value(), "datagen: give exactly one of --episodes and --seed-range");
        if (!f->seed_range.empty()) parse_seed_range(f->seed_range, &o.seed_begin, &o.seed_end);
        else {
          MISO_CHECK(*f->episodes > 0, "--episodes must be > 0 (got ", *f->episodes, ")");
          o.seed_begin = 0;
          o.seed_end = static_cast<std::uint64_t>(*f->episodes);
        }
        MISO_CHECK(!f->steps || *f->steps >= 1, "--steps must be >= 1 (got ", f->steps.value_or(0),
                   "; leave it out for the task's episode length)");
        MISO_CHECK(f->chunk >= 1, "--chunk must be >= 1 (got ", f->chunk, ")");
        o.steps = f->steps.value_or(0);  // DatagenOptions: 0 is the task's
        o.chunk_episodes = f->chunk;
        o.out = f->out;
        o.backend = miso::tools::checked_backend(f->backend);
        return miso::dist::run_ranked(comm, [&] {
          miso::dist::run_datagen_sharded(o, comm);
          if (comm.size() == 1) std::cout << "wrote " << f->out << "\n";
          else if (comm.root()) std::cout << "wrote " << f->out << " (" << comm.size() << " ranks)\n";
          return 0;
        });
      };
    });

}  // namespace
