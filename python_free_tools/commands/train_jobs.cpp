// `miso train-jobs`: many `miso train` runs from one job file, several at a time in one process, so
// that they share the GPU (one CUDA stream each: small kernels of different jobs overlap, which
// separate processes cannot do without MPS) and each dataset file is loaded once. Made for training
// that spans several short sessions on a lent machine: a job whose --out exists is complete and
// skipped; one whose checkpoint exists resumes from it; --time-limit-min makes every running job stop
// at an epoch boundary before the limit with a checkpoint, so rerunning the same command later
// continues each job to the bits of an uninterrupted run (trainer.hpp).
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <sys/stat.h>
#include <thread>

#include "command_registry.hpp"
#include "commands/train_flags.hpp"
#include "host/io/dataset.hpp"
#include "host/nn/trainer.hpp"
#include "miso/atomic_file.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"

namespace {

using miso::tools::TrainFlags;
using Clock = std::chrono::steady_clock;

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

std::string base_name(const std::string& p) {
  const size_t slash = p.find_last_of('/');
  std::string b = slash == std::string::npos ? p : p.substr(slash + 1);
  const std::string ext = ".safetensors";
  if (b.size() > ext.size() && b.compare(b.size() - ext.size(), ext.size(), ext) == 0) b.resize(b.size() - ext.size());
  return b;
}

struct Job {
  int line = 0;
  std::string text;  //!< the job's flags as written
  TrainFlags flags;
  miso::nn::TrainOptions options;
  std::string log;
  // Filled when it ran.
  std::string status = "pending";  //!< pending | skipped (complete) | done | stopped | failed
  std::string error;
  int epochs_done = 0;
  double wall_s = 0, samples_per_s = 0;
  bool resumed = false;
};

// Parses one line of train flags with `miso train`'s own option definitions.
void parse_job(Job& j, const std::string& where) {
  CLI::App app("job");
  miso::tools::add_train_flags(app, j.flags);
  try {
    app.parse(j.text, false);
  } catch (const CLI::ParseError& e) {
    throw miso::Error(where + ": " + e.what());
  }
  try {
    j.options = miso::tools::train_options_from(j.flags);
  } catch (const miso::Error& e) {
    throw miso::Error(where + ": " + e.what());
  }
  MISO_CHECK(j.flags.resume.empty(), where, ": give no --resume (a job resumes from its own checkpoint when it exists)");
  MISO_CHECK(!j.flags.stop_after && j.flags.time_limit_min == 0, where,
             ": --stop-after-epochs and --time-limit-min belong to train-jobs' own --time-limit-min");
}

std::vector<Job> read_jobs(const std::string& path, const std::string& log_dir) {
  std::ifstream in(path);
  MISO_CHECK(in.good(), "train-jobs: cannot read the job file '", path, "'");
  std::vector<Job> jobs;
  std::string line;
  int n = 0;
  std::set<std::string> outs, ckpts;
  while (std::getline(in, line)) {
    ++n;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    Job j;
    j.line = n;
    j.text = line;
    const std::string where = path + ":" + std::to_string(n);
    parse_job(j, where);
    MISO_CHECK(outs.insert(j.flags.out).second, where, ": --out ", j.flags.out, " is another job's too");
    MISO_CHECK(ckpts.insert(j.options.checkpoint).second, where, ": checkpoint ", j.options.checkpoint, " is another job's too");
    j.log = log_dir + "/" + j.flags.task + "_" + base_name(j.flags.out) + ".log";
    // A job that could not write its checkpoint would fail only after its first epoch.
    for (const std::string& p : {j.flags.out, j.options.checkpoint, j.log}) {
      const std::filesystem::path dir = std::filesystem::path(p).parent_path();
      std::error_code ec;
      if (!dir.empty()) std::filesystem::create_directories(dir, ec);
      MISO_CHECK(!ec, where, ": cannot create the folder '", dir.string(), "': ", ec.message());
    }
    jobs.push_back(std::move(j));
  }
  MISO_CHECK(!jobs.empty(), "train-jobs: no job in '", path, "'");
  return jobs;
}

// Datasets by path, each read once however many jobs use it.
class DatasetCache {
 public:
  std::shared_ptr<const miso::io::Dataset> get(const std::string& path) {
    std::shared_ptr<Entry> e;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto& slot = entries_[path];
      if (!slot) slot = std::make_shared<Entry>();
      e = slot;
    }
    std::call_once(e->once, [&] {
      try {
        e->data = std::make_shared<const miso::io::Dataset>(miso::io::load_dataset(path));
      } catch (const std::exception& ex) {
        e->error = ex.what();
      }
    });
    if (!e->error.empty()) throw miso::Error(e->error);
    return e->data;
  }

 private:
  struct Entry {
    std::once_flag once;
    std::shared_ptr<const miso::io::Dataset> data;
    std::string error;
  };
  std::mutex mu_;
  std::map<std::string, std::shared_ptr<Entry>> entries_;
};

void run_job(Job& j, DatasetCache& cache, Clock::time_point deadline, bool limited, const std::string& stop_file) {
  const auto t0 = Clock::now();
  std::FILE* log = std::fopen(j.log.c_str(), "a");
  MISO_CHECK(log, "train-jobs: cannot write the log '", j.log, "'");
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> closer(log, &std::fclose);
  std::fprintf(log, "== line %d: %s\n", j.line, j.text.c_str());
  try {
    const auto data = cache.get(j.flags.data);
    MISO_CHECK(data->task == j.flags.task, "--task ", j.flags.task, " does not match the dataset's task '", data->task, "'");
    miso::nn::TrainOptions o = j.options;
    if (exists(o.checkpoint)) {
      o.resume = o.checkpoint;
      j.resumed = true;
      std::fprintf(log, "resuming from %s\n", o.checkpoint.c_str());
    }
    if (limited) o.time_limit_s = std::max(1e-3, std::chrono::duration<double>(deadline - Clock::now()).count());
    if (!stop_file.empty()) o.stop_requested = [stop_file] { return exists(stop_file); };
    if (!j.flags.quiet) o.progress = [log](const miso::nn::EpochReport& r) { miso::tools::print_epoch(log, r); };
    const miso::nn::TrainResult r = miso::nn::train_model(*data, o);
    j.epochs_done = r.epochs_done;
    j.samples_per_s = r.samples_per_s;
    if (r.complete) {
      miso::nn::save_model(j.flags.out, r.best);
      j.status = "done";
      std::fprintf(log, "done: %d epochs; best model -> %s\n", r.epochs_done, j.flags.out.c_str());
    } else {
      j.status = "stopped";
      std::fprintf(log, "stopped at epoch %d of %d (time limit); checkpoint %s\n", r.epochs_done, o.epochs, o.checkpoint.c_str());
    }
  } catch (const std::exception& e) {
    j.status = "failed";
    j.error = e.what();
    std::fprintf(log, "failed: %s\n", e.what());
  }
  j.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
}

nlohmann::json summary_json(const std::vector<Job>& jobs, double wall_s) {
  nlohmann::json rows = nlohmann::json::array();
  for (const Job& j : jobs)
    rows.push_back({{"line", j.line}, {"job", j.text}, {"out", j.flags.out}, {"status", j.status}, {"error", j.error},
                    {"resumed", j.resumed}, {"epochs_done", j.epochs_done}, {"epochs", j.options.epochs},
                    {"wall_s", j.wall_s}, {"samples_per_s", j.samples_per_s}});
  return {{"wall_s", wall_s}, {"jobs", rows}};
}

struct JobsFlags {
  std::string jobs, log_dir = ".", summary, stop_file;
  int parallel = 4;
  double time_limit_min = 0;
  bool dry_run = false;
};

MISO_COMMAND(
    "train-jobs",
    "Run the `miso train` jobs of a file (one job a line: train's flags; '#' starts a comment), --parallel at a "
    "time in one process, in file order. A job whose --out exists is complete and skipped; one whose checkpoint "
    "exists resumes from it. With --time-limit-min every job stops at an epoch boundary before the limit and "
    "writes a checkpoint: rerun the same command (on another day, another machine) to continue. Each job logs "
    "to LOG_DIR/<task>_<out name>.log. Exit 0: every job complete; 3: some stopped by the limit (rerun to continue); "
    "2: a job failed or the file is invalid (every line is checked before anything runs).",
    [](CLI::App& sub) {
      auto f = std::make_shared<JobsFlags>();
      sub.add_option("--jobs", f->jobs, "job file")->required();
      sub.add_option("--parallel", f->parallel, "jobs trained at the same time (threads; on the GPU one stream each)")
          ->capture_default_str();
      sub.add_option("--time-limit-min", f->time_limit_min, "stop every job before this many minutes (0: no limit)")
          ->capture_default_str();
      sub.add_option("--log-dir", f->log_dir, "where each job's log goes")->capture_default_str();
      sub.add_option("--summary", f->summary, "write a JSON summary (status, epochs, wall time, samples/s per job)");
      sub.add_option("--stop-file", f->stop_file,
                     "when this file appears, every job stops at its next epoch boundary as at the time limit (and no "
                     "new job starts)");
      sub.add_flag("--dry-run", f->dry_run, "check the job file and print what would run");
      return [f]() {
        MISO_CHECK(f->parallel >= 1, "--parallel must be >= 1 (got ", f->parallel, ")");
        MISO_CHECK(std::isfinite(f->time_limit_min) && f->time_limit_min >= 0, "--time-limit-min must be >= 0 (got ",
                   f->time_limit_min, ")");
        std::vector<Job> jobs = read_jobs(f->jobs, f->log_dir);
        const auto t0 = Clock::now();
        const bool limited = f->time_limit_min > 0;
        const auto deadline = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(60.0 * f->time_limit_min));
        for (Job& j : jobs)
          if (exists(j.flags.out)) j.status = "skipped";
        if (f->dry_run) {
          for (const Job& j : jobs)
            std::printf("line %d: %s%s\n", j.line, j.status == "skipped" ? "complete, skipped: " : (exists(j.options.checkpoint) ? "resume: " : "start: "),
                        j.text.c_str());
          return 0;
        }
        DatasetCache cache;
        std::atomic<size_t> next{0};
        std::mutex print_mu;
        auto worker = [&] {
          for (size_t i = next++; i < jobs.size(); i = next++) {
            Job& j = jobs[i];
            if (j.status == "skipped") continue;
            if ((limited && Clock::now() >= deadline) || (!f->stop_file.empty() && exists(f->stop_file))) {
              j.status = "not started";
              continue;
            }
            {
              std::lock_guard<std::mutex> lock(print_mu);
              std::printf("start line %d: %s\n", j.line, j.flags.out.c_str());
              std::fflush(stdout);
            }
            run_job(j, cache, deadline, limited, f->stop_file);
            std::lock_guard<std::mutex> lock(print_mu);
            std::printf("%s line %d: %s (epoch %d/%d, %.0f s, %.0f samples/s)%s%s\n", j.status.c_str(), j.line, j.flags.out.c_str(),
                        j.epochs_done, j.options.epochs, j.wall_s, j.samples_per_s, j.error.empty() ? "" : ": ", j.error.c_str());
            std::fflush(stdout);
          }
        };
        std::vector<std::thread> pool;
        for (int t = 0; t < std::min<int>(f->parallel, static_cast<int>(jobs.size())); ++t) pool.emplace_back(worker);
        for (std::thread& t : pool) t.join();
        const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
        if (!f->summary.empty()) miso::write_file_atomic(f->summary, summary_json(jobs, wall).dump(1) + "\n");
        int done = 0, stopped = 0, failed = 0;
        for (const Job& j : jobs) {
          done += j.status == "done" || j.status == "skipped";
          stopped += j.status == "stopped" || j.status == "not started";
          failed += j.status == "failed";
        }
        std::printf("train-jobs: %d of %zu complete, %d to continue, %d failed (%.0f s)\n", done, jobs.size(), stopped, failed, wall);
        return failed ? 2 : stopped ? 3 : 0;
      };
    });

}  // namespace
