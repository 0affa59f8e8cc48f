// The scaling-in-K report: Markdown tables and line charts from Google Benchmark files and `miso eval`
// files. Built in memory first (build_report, what the tests check), then written (write_report).
// Charts: latency vs K per op (one series per backend and the other arguments), multi-output vs
// ensemble, throughput (items/s) vs B, CPU vs GPU ratios in a table, and cost vs K from eval files.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "plot/svg.hpp"
#include "report/bench_json.hpp"

namespace miso::report {

struct ReportOptions {
  std::string title = "miso benchmarks: scaling in K";
  std::string chart_prefix;  //!< file names of the charts start with this (e.g. "2026-12-14_")
};

struct Report {
  std::string markdown;
  std::vector<std::pair<std::string, plot::LineChart>> charts;  //!< (file name, chart), names relative to the .md
};

Report build_report(const std::vector<BenchFile>& benches, const std::vector<EvalFile>& evals, const ReportOptions& o = {});

//! Writes the charts (SVG + CSV) into the directory of md_path, then the Markdown, each atomically.
void write_report(const Report& r, const std::string& md_path);

}  // namespace miso::report
