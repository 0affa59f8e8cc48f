// `miso bench-report`: Google Benchmark JSON (+ `miso eval` JSON) -> a Markdown report with SVG charts,
// or, with --compare OLD NEW, the ratio per benchmark with regressions beyond the runs' spread flagged.
// Every input is read and checked before anything is written; outputs are written atomically.
#include <iostream>
#include <memory>

#include "command_registry.hpp"
#include "miso/atomic_file.hpp"
#include "miso/error.hpp"
#include "report/bench_json.hpp"
#include "report/compare.hpp"
#include "report/report.hpp"

namespace {

struct ReportFlags {
  std::vector<std::string> inputs, compare;
  std::string out, title = "miso benchmarks: scaling in K", prefix;
  double sigmas = 2.0, threshold = 0.10;
  bool fail_on_regression = false;
};

int run_compare(const ReportFlags& f) {
  const auto old_run = miso::report::read_bench_file(f.compare[0]);
  const auto new_run = miso::report::read_bench_file(f.compare[1]);
  miso::report::CompareOptions o;
  o.sigmas = f.sigmas;
  o.threshold = f.threshold;
  const auto c = miso::report::compare(old_run, new_run, o);
  const std::string md = miso::report::comparison_markdown(old_run, new_run, c, o);
  if (!f.out.empty()) miso::write_file_atomic(f.out, md);
  std::cout << md;
  return f.fail_on_regression && miso::report::any_regression(c) ? 1 : 0;
}

int run_report(const ReportFlags& f) {
  MISO_CHECK(!f.inputs.empty(), "bench-report: give at least one JSON file (or --compare OLD.json NEW.json)");
  MISO_CHECK(!f.out.empty(), "bench-report: --out REPORT.md is required");
  std::vector<miso::report::BenchFile> benches;
  std::vector<miso::report::EvalFile> evals;
  for (const auto& path : f.inputs) {
    auto in = miso::report::read_input(path);
    if (in.is_bench) benches.push_back(std::move(in.bench));
    else evals.push_back(std::move(in.eval));
  }
  miso::report::ReportOptions o;
  o.title = f.title;
  o.chart_prefix = f.prefix;
  const auto r = miso::report::build_report(benches, evals, o);
  miso::report::write_report(r, f.out);
  std::cout << "report: " << f.out << " (" << benches.size() << " benchmark file" << (benches.size() == 1 ? "" : "s") << ", "
            << evals.size() << " eval file" << (evals.size() == 1 ? "" : "s") << ", " << r.charts.size() << " charts)\n";
  return 0;
}

MISO_COMMAND(
    "bench-report",
    "Report on Google Benchmark JSON files (--benchmark_out_format=json) and miso eval JSON: a Markdown table per "
    "benchmark, multi-output vs ensemble, CPU vs GPU, and SVG charts (latency vs K, throughput vs B, cost vs K). "
    "With --compare OLD.json NEW.json: the time ratio per benchmark, regressions flagged beyond the runs' own spread "
    "(--sigmas combined standard deviations when both have repetitions, else --threshold).",
    [](CLI::App& sub) {
      auto f = std::make_shared<ReportFlags>();
      sub.add_option("inputs", f->inputs, "Google Benchmark JSON and miso eval JSON files");
      sub.add_option("--compare", f->compare, "OLD.json NEW.json: compare two benchmark runs")->expected(2);
      sub.add_option("--out", f->out, "write the Markdown here (charts beside it); with --compare optional");
      sub.add_option("--title", f->title, "report title")->capture_default_str();
      sub.add_option("--prefix", f->prefix, "chart file names start with this (e.g. a date)");
      sub.add_option("--sigmas", f->sigmas, "compare: combined standard deviations that count as a change")->capture_default_str();
      sub.add_option("--threshold", f->threshold, "compare: relative change that counts when a side is a single run")
          ->capture_default_str();
      sub.add_flag("--fail-on-regression", f->fail_on_regression, "compare: exit 1 when a regression is flagged");
      return [f]() {
        if (!f->compare.empty()) {
          MISO_CHECK(f->inputs.empty(), "bench-report: --compare takes exactly OLD.json NEW.json, not further files");
          return run_compare(*f);
        }
        return run_report(*f);
      };
    });

}  // namespace
