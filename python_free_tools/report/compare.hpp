// Two runs of the same benchmarks, side by side: the time ratio new/old per benchmark and whether the
// change is beyond the runs' own spread. With repetitions in both files (mean and stddev), a change is
// flagged when |new - old| > sigmas * sqrt(sd_old^2 + sd_new^2); when either side is a single run
// there is no spread to judge by, so the relative threshold applies instead (and the row says so).
#pragma once

#include <string>
#include <vector>

#include "report/bench_json.hpp"

namespace miso::report {

struct CompareOptions {
  double sigmas = 2.0;      //!< spread rule: how many combined standard deviations count as a change
  double threshold = 0.10;  //!< single-run rule: relative change that counts (0.10 = 10 %)
};

enum class Verdict { Same, Regression, Improvement, OnlyOld, OnlyNew, Error };
const char* verdict_name(Verdict v);  //!< "same", "REGRESSION", "improvement", "only in old", "only in new", "error"

struct Comparison {
  std::string name;
  double old_ns = 0, new_ns = 0;
  double ratio = 0;           //!< new / old time (> 1: slower)
  double old_sd = -1, new_sd = -1;
  bool by_spread = false;     //!< judged by the spread rule (both sides had repetitions)
  Verdict verdict = Verdict::Same;
};

//! Every benchmark of either file, in old's order then new-only ones.
std::vector<Comparison> compare(const BenchFile& old_run, const BenchFile& new_run, const CompareOptions& o = {});
bool any_regression(const std::vector<Comparison>& c);

//! The comparison as a Markdown document (header with both files' contexts, one row per benchmark).
std::string comparison_markdown(const BenchFile& old_run, const BenchFile& new_run, const std::vector<Comparison>& c,
                                const CompareOptions& o);

}  // namespace miso::report
