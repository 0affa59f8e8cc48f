// `miso bench-report` as the built binary: a report from benchmark + eval files, --compare with
// --fail-on-regression, and bad input (exit 2, the file named, no output written).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

namespace {

// Charts land beside the report, named --prefix + chart: this prefix keeps them per process too.
const std::string prefix = "bench_report_cli_" + std::to_string(::getpid()) + "_";
std::string tmp(const std::string& n) { return ::testing::TempDir() + "/" + prefix + n; }

int run(const std::string& args, std::string* out = nullptr) {
  static int calls = 0;
  const std::string log = tmp("log_" + std::to_string(calls++) + ".txt");
  const int rc = std::system((std::string(MISO_BIN) + " bench-report " + args + " > " + log + " 2>&1").c_str());
  if (out) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    *out = ss.str();
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

std::string read(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string bench(double us_a, double us_b) {
  nlohmann::json e = nlohmann::json::array();
  for (const auto& [name, t] : {std::pair<std::string, double>{"BM_cpu_forward_multi/B:1/K:1", us_a}, {"BM_cpu_forward_multi/B:1/K:2", us_b}})
    e.push_back({{"name", name}, {"run_name", name}, {"run_type", "iteration"}, {"iterations", 5}, {"real_time", t},
                 {"cpu_time", t}, {"time_unit", "us"}, {"items_per_second", 1e6 / t}});
  return nlohmann::json{{"context", {{"num_cpus", 2}}}, {"benchmarks", e}}.dump();
}

TEST(BenchReportCli, WritesReportAndComparesRuns) {
  std::ofstream(tmp("a.json")) << bench(100, 200);
  std::ofstream(tmp("b.json")) << bench(100, 300);
  std::ofstream(tmp("e.json")) << R"({"task": "toy", "setting": "one-off", "mode": "multiple", "optimizer": "box-ddp", "K": 4,
    "rows": [{"method": "miso-wta", "mean": 1.5, "se": 0.25, "n": 10}]})";
  std::string out;
  ASSERT_EQ(run(tmp("a.json") + " " + tmp("e.json") + " --out " + tmp("r.md") + " --prefix " + prefix + "p_", &out), 0) << out;
  const std::string md = read(tmp("r.md"));
  EXPECT_NE(md.find("| 1 | 2 | 200 µs | 1 | 5 k/s |"), std::string::npos) << md;
  EXPECT_NE(md.find("| miso-wta | 1.5 ± 0.25 |"), std::string::npos) << md;
  EXPECT_TRUE(exists(tmp("p_latency_vs_K_forward_multi.svg")));
  EXPECT_TRUE(exists(tmp("p_latency_vs_K_forward_multi.csv")));

  ASSERT_EQ(run("--compare " + tmp("a.json") + " " + tmp("b.json") + " --out " + tmp("c.md"), &out), 0) << out;
  EXPECT_NE(out.find("| 200 µs | 300 µs | 1.500 | 1 run | REGRESSION |"), std::string::npos) << out;
  EXPECT_EQ(read(tmp("c.md")), out);
  EXPECT_EQ(run("--compare " + tmp("a.json") + " " + tmp("b.json") + " --fail-on-regression", &out), 1) << out;
  EXPECT_EQ(run("--compare " + tmp("a.json") + " " + tmp("a.json") + " --fail-on-regression", &out), 0) << out;
}

TEST(BenchReportCli, BadInputExitsTwoNamingTheFileAndWritesNothing) {
  std::ofstream(tmp("good.json")) << bench(1, 2);
  std::ofstream(tmp("corrupt.json")) << "{\"benchmarks\": [{\"name\": ";
  std::string out;
  std::remove(tmp("bad.md").c_str());
  EXPECT_EQ(run(tmp("good.json") + " " + tmp("corrupt.json") + " --out " + tmp("bad.md") + " --prefix " + prefix, &out), 2) << out;
  EXPECT_NE(out.find("corrupt.json"), std::string::npos) << out;
  EXPECT_NE(out.find("not valid JSON"), std::string::npos) << out;
  EXPECT_FALSE(exists(tmp("bad.md")));
  EXPECT_FALSE(exists(tmp("latency_vs_K_forward_multi.svg")));
  EXPECT_EQ(run(tmp("missing.json") + " --out " + tmp("bad.md"), &out), 2) << out;
  EXPECT_NE(out.find("missing.json"), std::string::npos) << out;
  EXPECT_EQ(run("--compare " + tmp("good.json") + " " + tmp("missing.json"), &out), 2) << out;
  EXPECT_EQ(run(tmp("good.json"), &out), 2) << out;  // no --out
  EXPECT_NE(out.find("--out"), std::string::npos) << out;
}

}  // namespace
