// Reading what `miso bench-report` reports on: Google Benchmark JSON files (--benchmark_out_format=json)
// and `miso eval` JSON (one report, or {"sweep": [reports]} from --K-sweep). Repetitions of one
// benchmark are folded into one Measurement: the file's own mean/stddev aggregates when it has them,
// otherwise the mean and sample standard deviation of the repetitions; a single run has no spread.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace miso::report {

//! One benchmark of one file, e.g. BM_cpu_forward_multi/B:64/K:8/min_time:0.100/real_time.
struct Measurement {
  std::string name;      //!< run name without aggregate suffix
  std::string backend;   //!< "cpu" from BM_cpu_forward_multi ("" if the name has no BM_<backend>_ prefix)
  std::string op;        //!< "forward_multi"
  std::vector<std::pair<std::string, int64_t>> args;  //!< named arguments in order (unnamed: arg0, arg1, ...)
  double time_ns = 0;    //!< mean wall time per iteration (real_time; manual time where the benchmark set it)
  double stddev_ns = -1; //!< standard deviation over repetitions; < 0: unknown (a single run)
  int runs = 1;          //!< repetitions behind the mean
  double cpu_ns = 0;     //!< mean CPU time per iteration
  std::map<std::string, double> counters;  //!< items_per_second, bytes_per_second and user counters (means)
  std::string label;
  std::string error;     //!< non-empty when the benchmark reported an error (then no numbers)

  bool has_spread() const { return stddev_ns >= 0 && runs >= 2; }
  //! The argument called key, or fallback when absent.
  int64_t arg(const std::string& key, int64_t fallback = -1) const;
  //! "B=64 K=8", the arguments except those named in skip.
  std::string args_text(const std::vector<std::string>& skip = {}) const;
};

struct BenchFile {
  std::string path;
  nlohmann::json context;            //!< the file's "context" object (host, CPUs, date, custom keys)
  std::vector<Measurement> runs;     //!< in the file's order of first appearance
  const Measurement* find(const std::string& name) const;
};

//! One row of an eval report.
struct CostRow {
  std::string method;
  int K = 0;          //!< the K the report was asked for (MISO* then solves K + 1 candidates)
  int candidates = 0; //!< the row's own "K": candidates handed to the optimizer (MISO*: K + 1); 0 if absent
  double mean = 0, se = 0;
  int n = 0;
  double share_not_worse = -1;  //!< share_not_worse_than_warm_start; < 0 if absent
  std::vector<double> values;   //!< per instance (one-off) or per episode (sequential); empty if absent, else n of them
};
struct EvalFile {
  std::string path;
  std::string task, setting, mode, optimizer;
  int episodes = -1;           //!< -1 if absent
  long long first_seed = -1;   //!< -1 if absent
  std::vector<CostRow> rows;  //!< every report of the file (a sweep gives one row per method and K)
};

//! Splits a benchmark name into backend, op and named arguments (fills those fields of m).
void parse_name(const std::string& name, Measurement& m);

//! Parses Google Benchmark JSON text; `where` names the source in error messages.
BenchFile parse_bench_json(const nlohmann::json& doc, const std::string& where);
//! Parses `miso eval` JSON.
EvalFile parse_eval_json(const nlohmann::json& doc, const std::string& where);

//! A file given to bench-report: either kind, decided by its content. Throws miso::Error naming the
//! path when it is missing, not JSON, or neither kind.
struct InputFile {
  bool is_bench = false;
  BenchFile bench;
  EvalFile eval;
};
InputFile read_input(const std::string& path);
BenchFile read_bench_file(const std::string& path);

}  // namespace miso::report
