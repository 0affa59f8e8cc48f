// The report library of `miso bench-report` on small hand-written Google Benchmark and eval JSON:
// name parsing, folding of repetitions (aggregates, raw repetitions, single runs), units, the
// table values, the comparison's ratios and regression flags, and clear errors for bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>
#include <sys/stat.h>

#include "miso/error.hpp"
#include "report/bench_json.hpp"
#include "report/compare.hpp"
#include "report/report.hpp"

namespace {

using namespace miso::report;
using nlohmann::json;

std::string tmp(const std::string& n) { return ::testing::TempDir() + "/bench_report_" + n; }
void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }
bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

// One iteration entry of Google Benchmark's JSON.
json entry(const std::string& name, double real, const std::string& unit = "us", double items = 0) {
  json e = {{"name", name},         {"run_name", name}, {"run_type", "iteration"}, {"iterations", 10},
            {"real_time", real},    {"cpu_time", real}, {"time_unit", unit},       {"repetitions", 1}};
  if (items > 0) e["items_per_second"] = items;
  return e;
}
json aggregate(const std::string& name, const std::string& agg, double real, const std::string& unit = "us") {
  json e = entry(name, real, unit);
  e["name"] = name + "_" + agg;
  e["run_type"] = "aggregate";
  e["aggregate_name"] = agg;
  e["repetitions"] = 3;
  return e;
}
json bench_doc(const std::vector<json>& entries) {
  return {{"context", {{"host_name", "test"}, {"num_cpus", 2}, {"commit", "abc1234"}}}, {"benchmarks", entries}};
}

TEST(BenchReport, ParsesNamesIntoBackendOpAndArguments) {
  Measurement m;
  parse_name("BM_cpu_forward_multi/B:64/K:8/min_time:0.100/real_time", m);
  EXPECT_EQ(m.backend, "cpu");
  EXPECT_EQ(m.op, "forward_multi");
  ASSERT_EQ(m.args.size(), 2u);
  EXPECT_EQ(m.arg("B"), 64);
  EXPECT_EQ(m.arg("K"), 8);
  EXPECT_EQ(m.args_text({"K"}), "B=64");
  parse_name("BM_cuda_solve_driving_ilqr/1024/32/iterations:1/manual_time", m);
  EXPECT_EQ(m.backend, "cuda");
  EXPECT_EQ(m.op, "solve_driving_ilqr");
  EXPECT_EQ(m.args_text(), "arg0=1024 arg1=32");
  parse_name("plain", m);
  EXPECT_EQ(m.backend, "");
  EXPECT_EQ(m.op, "plain");
  EXPECT_TRUE(m.args.empty());
}

TEST(BenchReport, UsesTheFilesMeanAndStddevAggregates) {
  const std::string n = "BM_cpu_x/B:1";
  const BenchFile f = parse_bench_json(
      bench_doc({entry(n, 100), entry(n, 125), entry(n, 120), aggregate(n, "mean", 115), aggregate(n, "median", 120),
                 aggregate(n, "stddev", 13.2287566)}),
      "t.json");
  ASSERT_EQ(f.runs.size(), 1u);
  EXPECT_NEAR(f.runs[0].time_ns, 115e3, 1e-6);
  EXPECT_NEAR(f.runs[0].stddev_ns, 13228.7566, 1e-3);
  EXPECT_EQ(f.runs[0].runs, 3);
  EXPECT_TRUE(f.runs[0].has_spread());
  EXPECT_EQ(f.context["commit"], "abc1234");
}

TEST(BenchReport, FoldsRawRepetitionsIntoMeanAndSampleStddev) {
  const std::string n = "BM_cpu_y/K:4";
  const BenchFile f = parse_bench_json(bench_doc({entry(n, 1, "ms", 100), entry(n, 3, "ms", 300)}), "t.json");
  ASSERT_EQ(f.runs.size(), 1u);
  EXPECT_DOUBLE_EQ(f.runs[0].time_ns, 2e6);
  EXPECT_NEAR(f.runs[0].stddev_ns, std::sqrt(2.0) * 1e6, 1e-3);
  EXPECT_DOUBLE_EQ(f.runs[0].counters.at("items_per_second"), 200);
}

TEST(BenchReport, ASingleRunHasNoSpreadAndUnitsConvert) {
  const BenchFile f = parse_bench_json(bench_doc({entry("BM_cpu_a", 2, "s"), entry("BM_cpu_b", 7, "ns")}), "t.json");
  ASSERT_EQ(f.runs.size(), 2u);
  EXPECT_DOUBLE_EQ(f.runs[0].time_ns, 2e9);
  EXPECT_FALSE(f.runs[0].has_spread());
  EXPECT_EQ(f.runs[0].runs, 1);
  EXPECT_DOUBLE_EQ(f.runs[1].time_ns, 7);
}

// old/new with 3 repetitions each (mean, stddev) or single runs.
BenchFile run_of(const std::vector<std::tuple<std::string, double, double>>& v) {
  std::vector<json> e;
  for (const auto& [name, mean, sd] : v) {
    if (sd < 0) {
      e.push_back(entry(name, mean));
    } else {
      e.push_back(aggregate(name, "mean", mean));
      e.push_back(aggregate(name, "stddev", sd));
    }
  }
  return parse_bench_json(bench_doc(e), "run.json");
}

TEST(BenchReport, CompareFlagsChangesBeyondTheSpread) {
  const BenchFile old_run = run_of({{"BM_cpu_reg", 100, 2}, {"BM_cpu_noise", 100, 2}, {"BM_cpu_fast", 100, 2},
                                    {"BM_cpu_wide", 100, 20}, {"BM_cpu_single", 100, -1}, {"BM_cpu_gone", 100, 2}});
  const BenchFile new_run = run_of({{"BM_cpu_reg", 110, 2}, {"BM_cpu_noise", 103, 2}, {"BM_cpu_fast", 90, 2},
                                    {"BM_cpu_wide", 130, 20}, {"BM_cpu_single", 105, -1}, {"BM_cpu_added", 1, 2}});
  const auto c = compare(old_run, new_run);
  ASSERT_EQ(c.size(), 7u);
  auto at = [&](const std::string& n) {
    for (const auto& x : c)
      if (x.name == n) return x;
    ADD_FAILURE() << n;
    return Comparison{};
  };
  EXPECT_DOUBLE_EQ(at("BM_cpu_reg").ratio, 1.1);
  EXPECT_EQ(at("BM_cpu_reg").verdict, Verdict::Regression);  // 10 > 2 * sqrt(2^2 + 2^2) = 5.66
  EXPECT_TRUE(at("BM_cpu_reg").by_spread);
  EXPECT_DOUBLE_EQ(at("BM_cpu_noise").ratio, 1.03);
  EXPECT_EQ(at("BM_cpu_noise").verdict, Verdict::Same);      // 3 < 5.66
  EXPECT_EQ(at("BM_cpu_fast").verdict, Verdict::Improvement);
  EXPECT_EQ(at("BM_cpu_wide").verdict, Verdict::Same);       // 30 % slower but within 2 * 28.3 of a noisy run
  EXPECT_EQ(at("BM_cpu_single").verdict, Verdict::Same);     // 5 % < 10 % threshold (no spread)
  EXPECT_FALSE(at("BM_cpu_single").by_spread);
  EXPECT_EQ(at("BM_cpu_gone").verdict, Verdict::OnlyOld);
  EXPECT_EQ(at("BM_cpu_added").verdict, Verdict::OnlyNew);
  EXPECT_TRUE(any_regression(c));

  CompareOptions strict;
  strict.threshold = 0.04;
  strict.sigmas = 10;
  const auto s = compare(old_run, new_run, strict);
  for (const auto& x : s) {
    if (x.name == "BM_cpu_single") EXPECT_EQ(x.verdict, Verdict::Regression);  // 5 % > 4 %
    if (x.name == "BM_cpu_reg") EXPECT_EQ(x.verdict, Verdict::Same);           // 10 < 10 * 2.83
  }
  const std::string md = comparison_markdown(old_run, new_run, c, {});
  EXPECT_NE(md.find("| `BM_cpu_reg` | 100 ± 2 µs | 110 ± 2 µs | 1.100 | spread | REGRESSION |"), std::string::npos) << md;
  EXPECT_NE(md.find("| `BM_cpu_single` | 100 µs | 105 µs | 1.050 | 1 run | same |"), std::string::npos) << md;
  EXPECT_NE(md.find("**1 regression, 1 improvement**"), std::string::npos) << md;

  CompareOptions bad;
  bad.sigmas = 0;
  EXPECT_THROW(compare(old_run, new_run, bad), miso::Error);
}

const miso::plot::LineChart* chart(const Report& r, const std::string& file) {
  for (const auto& [f, c] : r.charts)
    if (f == file) return &c;
  return nullptr;
}

TEST(BenchReport, TablesChartsAndCpuVsGpu) {
  const BenchFile cpu = parse_bench_json(bench_doc({entry("BM_cpu_forward_multi/B:1/K:1", 500, "us", 2000),
                                                    entry("BM_cpu_forward_multi/B:1/K:2", 1, "ms", 1000),
                                                    entry("BM_cpu_forward_multi/B:64/K:2", 8, "ms", 8000),
                                                    entry("BM_cpu_forward_ensemble/B:1/K:1", 0.5, "ms", 2000),
                                                    entry("BM_cpu_forward_ensemble/B:1/K:2", 4, "ms", 250)}),
                                         "cpu.json");
  // The GPU file holds a CPU twin measured on its own (16-core) machine.
  json gpu_doc = bench_doc({entry("BM_cuda_forward_multi/B:1/K:2", 100, "us"), entry("BM_cpu_forward_multi/B:1/K:2", 2, "ms")});
  gpu_doc["context"]["num_cpus"] = 16;
  const BenchFile gpu = parse_bench_json(gpu_doc, "gpu.json");
  const json sweep = {{"sweep",
                       {{{"task", "cartpole"}, {"setting", "one-off"}, {"mode", "multiple"}, {"optimizer", "box-ddp"}, {"K", 1},
                         {"rows", {{{"method", "miso-wta"}, {"mean", 9.0}, {"se", 0.5}, {"n", 100}}}}},
                        {{"task", "cartpole"}, {"setting", "one-off"}, {"mode", "multiple"}, {"optimizer", "box-ddp"}, {"K", 2},
                         {"rows", {{{"method", "miso-wta"}, {"mean", 8.0}, {"se", 0.4}, {"n", 100}}}}}}}};
  const EvalFile ev = parse_eval_json(sweep, "eval.json");
  const Report r = build_report({cpu, gpu}, {ev});
  const std::string& md = r.markdown;
  EXPECT_NE(md.find("| 2 | 1 ms | 4 ms | 4.00× |"), std::string::npos) << md;       // ensemble / multi
  EXPECT_NE(md.find("| 1 | 500 µs | 500 µs | 1.00× |"), std::string::npos) << md;
  const size_t same = md.find("### Same machine (file #2)"), cross = md.find("### CPU of file #1 vs the other backends of file #2");
  ASSERT_NE(same, std::string::npos) << md;
  ASSERT_NE(cross, std::string::npos) << md;
  EXPECT_EQ(md.find("| forward_multi | B=1 K=2 | 2 ms | 100 µs | 20× |"), md.find("| forward_multi", same)) << md;
  EXPECT_EQ(md.find("| forward_multi | B=1 K=2 | 1 ms | 100 µs | 10× |"), md.find("| forward_multi", cross)) << md;
  EXPECT_NE(md.find("| miso-wta | 9 ± 0.5 | 8 ± 0.4 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 1 | 2 | 1 ms | 1 | 1 k/s |"), std::string::npos) << md;        // the per-benchmark table
  EXPECT_NE(md.find("commit abc1234"), std::string::npos) << md;

  const miso::plot::LineChart* ens = chart(r, "miso_vs_ensemble.svg");
  ASSERT_NE(ens, nullptr);
  ASSERT_EQ(ens->series.size(), 2u);
  EXPECT_EQ(ens->series[1].name, "cpu ensemble B=1");
  EXPECT_EQ(ens->series[1].y, (std::vector<double>{0.5, 4.0}));
  const miso::plot::LineChart* lat = chart(r, "latency_vs_K_forward_multi.svg");
  ASSERT_NE(lat, nullptr);
  ASSERT_EQ(lat->series.size(), 4u);  // the 2-core cpu at B=1 over K = 1, 2 and at B=64, cuda B=1, the 16-core cpu B=1
  EXPECT_EQ(lat->series[0].name, "cpu 2-core B=1");
  EXPECT_EQ(lat->series[3].name, "cpu 16-core B=1");
  EXPECT_EQ(lat->series[2].name, "cuda B=1");
  EXPECT_EQ(lat->series[0].x, (std::vector<double>{1, 2}));
  EXPECT_EQ(lat->series[0].y, (std::vector<double>{0.5, 1.0}));
  const miso::plot::LineChart* thr = chart(r, "throughput_vs_B_forward_multi.svg");
  ASSERT_NE(thr, nullptr);
  ASSERT_EQ(thr->series[1].name, "cpu 2-core K=2");  // problems per second = B / time
  EXPECT_EQ(thr->series[1].x, (std::vector<double>{1, 64}));
  EXPECT_EQ(thr->series[1].y, (std::vector<double>{1000, 8000}));
  const miso::plot::LineChart* cost = chart(r, "cost_vs_K_cartpole_one-off_multiple.svg");
  ASSERT_NE(cost, nullptr);
  EXPECT_EQ(cost->series[0].y, (std::vector<double>{9.0, 8.0}));
  EXPECT_EQ(cost->series[0].err, (std::vector<double>{0.5, 0.4}));

  ::mkdir(tmp("out").c_str(), 0755);
  write_report(r, tmp("out/report.md"));
  EXPECT_TRUE(exists(tmp("out/report.md")));
  EXPECT_TRUE(exists(tmp("out/miso_vs_ensemble.svg")));
  EXPECT_TRUE(exists(tmp("out/miso_vs_ensemble.csv")));
}

void expect_error(const std::function<void()>& f, const std::vector<std::string>& needles) {
  try {
    f();
    ADD_FAILURE() << "no error";
  } catch (const miso::Error& e) {
    for (const auto& n : needles) EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what();
  }
}

TEST(BenchReport, BadInputGivesErrorsNamingFileAndField) {
  expect_error([] { read_input(tmp("does_not_exist.json")); }, {"does_not_exist.json"});
  write(tmp("corrupt.json"), "{\"benchmarks\": [");
  expect_error([] { read_input(tmp("corrupt.json")); }, {"corrupt.json", "not valid JSON"});
  write(tmp("other.json"), "{\"hello\": 1}");
  expect_error([] { read_input(tmp("other.json")); }, {"other.json", "neither"});
  json no_time = bench_doc({entry("BM_cpu_a", 1)});
  no_time["benchmarks"][0].erase("real_time");
  expect_error([&] { parse_bench_json(no_time, "f.json"); }, {"f.json", "benchmarks[0]", "real_time"});
  json bad_unit = bench_doc({entry("BM_cpu_a", 1, "hours")});
  expect_error([&] { parse_bench_json(bad_unit, "f.json"); }, {"time_unit", "hours"});
  expect_error([] { parse_bench_json(json{{"benchmarks", 3}}, "f.json"); }, {"benchmarks"});
  const json no_se = {{"task", "toy"}, {"K", 4}, {"rows", {{{"method", "warm-start"}, {"mean", 1.0}, {"n", 3}}}}};
  expect_error([&] { parse_eval_json(no_se, "e.json"); }, {"e.json", "rows[0]", "'se'"});
  json valid_eval = no_se;
  valid_eval["rows"][0]["se"] = 0.1;
  write(tmp("eval_only.json"), valid_eval.dump());
  expect_error([] { read_bench_file(tmp("eval_only.json")); }, {"eval report"});
  expect_error([] { build_report({}, {}); }, {"no input"});
}

TEST(BenchReport, ThroughputChartKeepsFourKValuesWhenTheLegendWouldOverflow) {
  std::vector<json> e;
  for (int B : {1, 2})
    for (int K = 1; K <= 16; ++K) e.push_back(entry("BM_cpu_op/B:" + std::to_string(B) + "/K:" + std::to_string(K), 1));
  const Report r = build_report({parse_bench_json(bench_doc(e), "f.json")}, {});
  const miso::plot::LineChart* thr = chart(r, "throughput_vs_B_op.svg");
  ASSERT_NE(thr, nullptr);
  ASSERT_EQ(thr->series.size(), 4u);
  EXPECT_EQ(thr->series[0].name, "cpu K=1");
  EXPECT_EQ(thr->series[1].name, "cpu K=6");  // sorted K 1..16: indices 0, 5, 10, 15
  EXPECT_EQ(thr->series[3].name, "cpu K=16");
  EXPECT_EQ(chart(r, "latency_vs_K_op.svg")->series.size(), 2u);  // K is the x axis there: nothing dropped
}

TEST(BenchReport, ErroredBenchmarksAreMarkedNotAveraged) {
  json doc = bench_doc({entry("BM_cpu_ok", 1)});
  doc["benchmarks"].push_back({{"name", "BM_cpu_bad"}, {"run_name", "BM_cpu_bad"}, {"run_type", "iteration"},
                               {"error_occurred", true}, {"error_message", "out of memory"}});
  const BenchFile f = parse_bench_json(doc, "f.json");
  ASSERT_EQ(f.runs.size(), 2u);
  EXPECT_EQ(f.runs[1].error, "out of memory");
  const Report r = build_report({f}, {});
  EXPECT_NE(r.markdown.find("error: out of memory"), std::string::npos) << r.markdown;
}

}  // namespace
