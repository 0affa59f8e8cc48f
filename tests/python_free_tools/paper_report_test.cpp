// The paper-scale results page (`miso paper-report`, report/paper_scale.*) on small hand-written eval
// reports: the ratio and its SE (paired, clustered by episode, the unpaired fallback), the ordering
// verdict, the paper's tables file of the repository, the page's cells, and clear errors for a missing
// run file, malformed JSON and a file that is not the run its name says; then the command itself.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

#include "miso/error.hpp"
#include "report/paper_scale.hpp"

namespace {

using namespace miso::report;
using namespace miso::report::paper;
using nlohmann::json;

const std::string repo_tables = std::string(MISO_SOURCE_DIR) + "/bench/results/paper_scale/paper_tables.json";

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

// A fresh folder per test.
std::string fresh_dir(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/paper_report_" + std::to_string(::getpid()) + "_" + name;
  std::system(("rm -rf '" + d + "' && mkdir -p '" + d + "'").c_str());
  return d;
}

// Expects f to throw miso::Error whose message contains every part.
void expect_error(const std::function<void()>& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no error thrown";
  } catch (const miso::Error& e) {
    for (const auto& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what() << " lacks " << p;
  }
}

CostRow row_of(std::vector<double> v) {
  CostRow r;
  r.values = v;
  r.n = static_cast<int>(v.size());
  double m = 0;
  for (double x : v) m += x;
  m /= r.n;
  double ss = 0;
  for (double x : v) ss += (x - m) * (x - m);
  r.mean = m;
  r.se = r.n > 1 ? std::sqrt(ss / (r.n - 1)) / std::sqrt(double(r.n)) : 0;
  return r;
}

TEST(PaperReportMath, PairedRatioAndItsStandardError) {
  // r = mean a / mean b = 4 / (7/3) = 12/7; (a_i - r b_i) / mean b = {6, 12, -18} / 49.
  const Ratio r = paired_ratio({2, 4, 6}, {1, 2, 4});
  EXPECT_TRUE(r.paired);
  EXPECT_NEAR(r.ratio, 12.0 / 7.0, 1e-12);
  EXPECT_NEAR(r.se, std::sqrt((36.0 + 144 + 324) / 2401 / 2) / std::sqrt(3.0), 1e-12);
  EXPECT_LT(r.se_clustered, 0);  // no clusters asked for

  // Clusters: 2 episodes of 2 instances. a - r b = {-1, 1, -2, 2} sums to 0 within each episode.
  const Ratio c0 = paired_ratio({1, 3, 2, 6}, {1, 1, 2, 2}, 2);
  EXPECT_NEAR(c0.ratio, 2.0, 1e-12);
  EXPECT_NEAR(c0.se, std::sqrt(40.0 / 9 / 3) / 2, 1e-12);
  EXPECT_NEAR(c0.se_clustered, 0.0, 1e-12);
  // r = 7/3; episode sums of (a - r b) / 1.5 = {-4/9, 4/9}: sqrt(2 * 32/81) / 4 = 2/9.
  const Ratio c1 = paired_ratio({1, 3, 2, 8}, {1, 1, 2, 2}, 2);
  EXPECT_NEAR(c1.ratio, 7.0 / 3.0, 1e-12);
  EXPECT_NEAR(c1.se_clustered, 2.0 / 9.0, 1e-12);
  // A cluster count that does not divide n gives no clustered SE.
  EXPECT_LT(paired_ratio({1, 3, 2, 8}, {1, 1, 2, 2}, 3).se_clustered, 0);

  // Unpaired delta method: sqrt(se_a^2 + r^2 se_b^2) / mean_b.
  const Ratio d = delta_ratio(4, 0.4, 2, 0.1);
  EXPECT_FALSE(d.paired);
  EXPECT_NEAR(d.ratio, 2.0, 1e-12);
  EXPECT_NEAR(d.se, std::sqrt(0.16 + 4 * 0.01) / 2, 1e-12);
}

TEST(PaperReportMath, PairingIsUsedOnlyWhereItHolds) {
  // b = a * 0.5 + small noise: strongly correlated, so the paired SE is far below the unpaired one.
  const CostRow a = row_of({10, 20, 30, 40}), b = row_of({5.1, 9.9, 15.2, 19.8});
  const Ratio paired = ratio_of(a, b, true);
  const Ratio unpaired = ratio_of(a, b, false);
  EXPECT_TRUE(paired.paired);
  EXPECT_FALSE(unpaired.paired);
  EXPECT_NEAR(paired.ratio, unpaired.ratio, 1e-12);
  EXPECT_LT(paired.se * 10, unpaired.se);
  EXPECT_NEAR(unpaired.se, delta_ratio(a.mean, a.se, b.mean, b.se).se, 1e-12);
  // Values of different lengths or absent: the unpaired formula.
  CostRow no_values = b;
  no_values.values.clear();
  EXPECT_FALSE(ratio_of(a, no_values, true).paired);
  EXPECT_FALSE(ratio_of(a, row_of({1, 2, 3}), true).paired);

  const Difference dp = difference_of(row_of({3, 5}), row_of({1, 2}), true);
  EXPECT_TRUE(dp.paired);
  EXPECT_NEAR(dp.mean, 2.5, 1e-12);
  EXPECT_NEAR(dp.se, 0.5, 1e-12);  // d = {2, 3}: sd 0.7071 / sqrt 2
  const Difference du = difference_of(row_of({3, 5}), row_of({1, 2}), false);
  EXPECT_FALSE(du.paired);
  EXPECT_NEAR(du.se, std::sqrt(1.0 + 0.25), 1e-12);
}

Ordering order_of(const std::map<std::string, double>& m) {
  return ordering([&](const std::string& k) -> const double* {
    auto it = m.find(k);
    return it == m.end() ? nullptr : &it->second;
  });
}

TEST(PaperReportOrdering, Verdicts) {
  const Ordering ok = order_of({{"miso-wta", 1}, {"miso-mix", 0.9}, {"ensemble", 3}, {"regression", 5}, {"warm-start", 9}});
  EXPECT_TRUE(ok.complete);
  EXPECT_TRUE(ok.holds);
  EXPECT_EQ(ok.miso, "miso-mix");  // the better of the two
  EXPECT_EQ(ordering_text(ok), "**holds**: miso-mix 0.9 < ensemble 3 < regression 5 < warm-start 9");

  // The paper's reacher, sequential: regression 19.56 is above the warm start 13.48.
  const Ordering bad = order_of({{"miso-wta", 2.72}, {"miso-mix", 2.44}, {"ensemble", 8.4}, {"regression", 19.56}, {"warm-start", 13.48}});
  EXPECT_TRUE(bad.complete);
  EXPECT_FALSE(bad.holds);
  ASSERT_EQ(bad.steps.size(), 3u);
  EXPECT_TRUE(bad.steps[0].holds);
  EXPECT_TRUE(bad.steps[1].holds);
  EXPECT_FALSE(bad.steps[2].holds);
  EXPECT_NE(ordering_text(bad).find("does not hold"), std::string::npos);
  EXPECT_NE(ordering_text(bad).find("regression 19.56 > warm-start 13.48"), std::string::npos);

  // MISO worse than the ensemble breaks it too; a tie is not "<".
  EXPECT_FALSE(order_of({{"miso-wta", 4}, {"miso-mix", 5}, {"ensemble", 3}, {"regression", 6}, {"warm-start", 9}}).holds);
  EXPECT_FALSE(order_of({{"miso-wta", 3}, {"ensemble", 3}, {"regression", 6}, {"warm-start", 9}, {"miso-mix", 3}}).holds);

  const Ordering part = order_of({{"miso-wta", 1}, {"regression", 5}, {"warm-start", 9}});
  EXPECT_FALSE(part.complete);
  EXPECT_FALSE(part.holds);
  EXPECT_EQ(ordering_text(part), "cannot be checked (no miso-mix, ensemble)");

  // With differences: a step within 2 SE is named.
  const std::map<std::string, double> m{{"miso-wta", 1}, {"miso-mix", 2}, {"ensemble", 3}, {"regression", 5}, {"warm-start", 9}};
  const Ordering sig = ordering(
      [&](const std::string& k) -> const double* { return m.count(k) ? &m.at(k) : nullptr; },
      [&](const std::string& a, const std::string& b, Difference& d) {
        d.mean = m.at(a) - m.at(b);
        d.se = a == "ensemble" ? 1.5 : 0.1;  // ensemble - regression = -2 ± 1.5: within 2 SE
        d.paired = true;
        return true;
      });
  EXPECT_TRUE(sig.holds);
  EXPECT_NE(ordering_text(sig).find("within 2 SE: ensemble vs regression"), std::string::npos) << ordering_text(sig);
}

TEST(PaperReportTables, TheRepositorysPaperTables) {
  const PaperTables p = read_paper_tables(repo_tables);
  ASSERT_NE(p.find("single", "cartpole", "sequential", "miso-wta"), nullptr);
  EXPECT_DOUBLE_EQ(*p.find("single", "cartpole", "sequential", "miso-wta"), 0.83);
  EXPECT_DOUBLE_EQ(*p.find("multiple", "driving", "one-off", "miso-mix"), 33.52);
  EXPECT_DOUBLE_EQ(*p.find("single", "reacher", "one-off", "oracle"), 13.43);
  EXPECT_EQ(p.find("multiple", "cartpole", "sequential", "warm-start"), nullptr);
  bool from_single = false;
  const double* ws = p.find_or_single("multiple", "cartpole", "sequential", "warm-start", &from_single);
  ASSERT_NE(ws, nullptr);
  EXPECT_TRUE(from_single);
  EXPECT_DOUBLE_EQ(*ws, 11.69);
  EXPECT_EQ(p.find_or_single("multiple", "cartpole", "sequential", "miso-wta-star"), nullptr);
  EXPECT_DOUBLE_EQ(p.ablation.at("driving").at("sequential").at("miso-wta-nostate"), 151.4);
  // Every published cell: 3 tasks x 2 settings x (10 single + 7 multiple) methods.
  size_t cells = 0;
  for (const auto& [mode, a] : p.tables)
    for (const auto& [task, b] : a)
      for (const auto& [setting, c] : b) cells += c.size();
  EXPECT_EQ(cells, 3u * 2 * (10 + 7));
  // spec/paper_results.md, "What the claim is": the sequential single-optimizer ordering holds on cart-pole
  // and driving; on reacher the paper's own regression is above its warm start.
  auto paper_order = [&](const std::string& task, const std::string& setting) {
    return ordering([&](const std::string& m) { return p.find_or_single("single", task, setting, m); });
  };
  EXPECT_TRUE(paper_order("cartpole", "sequential").holds);
  EXPECT_TRUE(paper_order("driving", "sequential").holds);
  EXPECT_FALSE(paper_order("reacher", "sequential").holds);
  EXPECT_NEAR(*p.find("single", "cartpole", "sequential", "miso-mix") / *p.find("single", "cartpole", "sequential", "warm-start"),
              0.07, 0.005);
}

TEST(PaperReportTables, MalformedTablesAreRefused) {
  expect_error([] { parse_paper_tables(json::parse(R"({"rows": []})"), "t.json"); }, {"t.json", "\"tables\""});
  expect_error([] { parse_paper_tables(json::parse(R"({"tables": {"single": {"cartpole": {"one-off": {"miso-wta": "10.48"}}}}})"), "t.json"); },
               {"t.json", "tables.single.cartpole.one-off.miso-wta", "not a finite number"});
  const std::string d = fresh_dir("bad_tables");
  std::ofstream(d + "/t.json") << "{\"tables\": {";
  expect_error([&] { read_paper_tables(d + "/t.json"); }, {d + "/t.json", "not valid JSON"});
}

// ---- a whole set of hand-written run files

const std::vector<std::string> methods{"warm-start",   "warm-start-perturb", "regression",    "regression-perturb",
                                       "multi-output", "ensemble",           "miso-pd",       "miso-wta",
                                       "miso-mix",     "miso-pd-star",       "miso-wta-star", "miso-mix-star",
                                       "oracle"};

json row_json(const std::string& method, int K, const std::vector<double>& v) {
  const CostRow r = row_of(v);
  return {{"method", method}, {"K", K}, {"mean", r.mean}, {"se", r.se}, {"n", r.n},
          {"share_not_worse_than_warm_start", 0.5}, {"argmin_frequency", {1.0}}, {"values", v}};
}
json report_json(const std::string& task, const std::string& setting, const std::string& mode, int K, const json& rows) {
  return {{"task", task}, {"setting", setting}, {"mode", mode}, {"K", K}, {"episodes", 2}, {"first_seed", 1000000},
          {"optimizer", "box-ddp"}, {"rows", rows}};
}
// Values of the warm start (one-off: 2 episodes x 2 instances; sequential: 2 episodes), methods scaled.
std::vector<double> base(const std::string& setting) {
  return setting == "one-off" ? std::vector<double>{10, 12, 14, 12} : std::vector<double>{10, 14};
}
double scale(const std::string& m) {
  static const std::map<std::string, double> s{{"warm-start", 1},      {"warm-start-perturb", 0.9}, {"regression", 0.8},
                                               {"regression-perturb", 0.7}, {"multi-output", 0.8}, {"ensemble", 0.5},
                                               {"miso-pd", 0.8},       {"miso-wta", 0.2},           {"miso-mix", 0.25},
                                               {"miso-pd-star", 0.7},  {"miso-wta-star", 0.19},     {"miso-mix-star", 0.24},
                                               {"oracle", 0.3}};
  return s.at(m);
}
std::vector<double> scaled(const std::string& setting, double f, double wiggle = 0) {
  std::vector<double> v = base(setting);
  for (size_t i = 0; i < v.size(); ++i) v[i] = v[i] * f + (i % 2 ? wiggle : -wiggle);
  return v;
}

void write_json(const std::string& path, const json& j) { std::ofstream(path) << j.dump(1); }

// Every run the page expects, with overrides: (run, method) -> values.
void write_all(const std::string& dir, const std::map<std::pair<std::string, std::string>, std::vector<double>>& over = {}) {
  auto values = [&](const std::string& run, const std::string& setting, const std::string& m, double f) {
    auto it = over.find({run, m});
    return it != over.end() ? it->second : scaled(setting, f, 0.1);
  };
  for (const std::string task : {"cartpole", "reacher", "driving"})
    for (const std::string setting : {"one-off", "sequential"})
      for (const std::string mode : {"single", "multiple"}) {
        const std::string run = task + "_" + setting + "_" + mode;
        json rows = json::array();
        for (const auto& m : methods) {
          const int K = m == "warm-start" || m == "regression" || m == "oracle" ? 1 : (m.find("-star") != std::string::npos ? 33 : 32);
          rows.push_back(row_json(m, K, m == "warm-start" ? values(run, setting, m, 1) : values(run, setting, m, scale(m))));
        }
        write_json(dir + "/" + run + ".json", report_json(task, setting, mode, 32, rows));
        write_json(dir + "/" + run + ".run.json", {{"commit", "abc1234"}, {"cpu", "Test CPU"}, {"cores", 2}, {"wall_s", 1.5},
                                                   {"models", {{task + "/miso-wta.safetensors", "00ff"}}}});
      }
  for (const std::string task : {"cartpole", "driving"})
    for (const std::string setting : {"one-off", "sequential"}) {
      const std::string main = task + "_" + setting + "_single";
      json sweep = json::array();
      for (int K : {1, 2, 4, 8, 16, 32}) {
        std::vector<double> v = K == 32 ? values(main, setting, "miso-wta", scale("miso-wta"))
                                : K == 1 ? values(main, setting, "regression", scale("regression"))
                                         : scaled(setting, 0.8 - 0.02 * K, 0.1);
        sweep.push_back(report_json(task, setting, "single", K, json::array({row_json("miso-wta", K, v)})));
      }
      write_json(dir + "/" + task + "_" + setting + "_single_cost_vs_K.json", {{"sweep", sweep}});
    }
  for (const std::string setting : {"one-off", "sequential"}) {
    const std::string run = "driving_" + setting + "_single_nostate";
    json rows = json::array({row_json("warm-start", 1, values("driving_" + setting + "_single", setting, "warm-start", 1)),
                             row_json("miso-wta", 32, values(run, setting, "miso-wta", 0.8))});
    write_json(dir + "/" + run + ".json", report_json("driving", setting, "single", 32, rows));
  }
}

Options options_for(const std::string& dir) {
  Options o;
  o.dir = dir;
  o.paper_tables = repo_tables;
  o.out = dir + ".md";
  return o;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

TEST(PaperReportPage, CellsOfAHandWrittenSetOfRuns) {
  const std::string d = fresh_dir("page");
  // cartpole sequential single: warm start {10, 14} (mean 12), miso-wta {1, 2}: r = 0.125,
  // (a - r b) / 12 = {-0.25, 0.25} / 12: sd 0.25 * sqrt 2 / 12, SE = that / sqrt 2 = 0.0208.
  write_all(d, {{{"cartpole_sequential_single", "warm-start"}, {10, 14}}, {{"cartpole_sequential_single", "miso-wta"}, {1, 2}}});
  const PaperReport r = build_paper_report(options_for(d));
  const std::string& md = r.markdown;
  EXPECT_TRUE(r.missing.empty());
  EXPECT_TRUE(contains(md, "| warm-start | 1 | 12 ± 2 | 1 | 50.0 % | 11.69 | 1.000 |")) << md;
  EXPECT_TRUE(contains(md, "| miso-wta | 32 | 1.5 ± 0.5 | 0.125 ± 0.021 | 50.0 % | 0.83 | 0.071 |")) << md;
  // A one-off table has the by-episode column; MISO* has no paper cell; multiple takes K = 1 cells from single (¹).
  EXPECT_TRUE(contains(md, "| method | K | mean ± SE | ratio to warm start ± SE | by episode | ≤ WS | paper | paper ratio |"));
  EXPECT_TRUE(contains(md, "| miso-wta-star | 33 |"));
  EXPECT_TRUE(contains(md, "| 11.69 ¹ | 1.000 |")) << md;
  // Orderings: here it holds everywhere (0.2 < 0.5 < 0.8 < 1); the paper's reacher sequential does not.
  EXPECT_TRUE(contains(md, "| cartpole | sequential | single | 0.125 ± 0.021 (miso-wta) | 0.068 (miso-mix) |")) << md;
  EXPECT_TRUE(contains(md, "| reacher | sequential | single |")) << md;
  EXPECT_TRUE(contains(md, "Paper: **does not hold**: miso-mix 2.44 < ensemble 8.4 < regression 19.56 > warm-start 13.48."));
  EXPECT_TRUE(contains(md, "Ordering here: **holds**: miso-wta")) << md;
  // The header names the commit, the machine, the episodes and the models' provenance.
  EXPECT_TRUE(contains(md, "abc1234"));
  EXPECT_TRUE(contains(md, "Test CPU, 2 cores"));
  EXPECT_TRUE(contains(md, "cartpole 2 (one-off: 4 instances)"));
  EXPECT_TRUE(contains(md, "python_free_tools/models/TRAINING.md"));
  // Sweep: K = 32 and K = 1 are the main table's miso-wta and regression; one chart per swept task.
  EXPECT_TRUE(contains(md, "one-off: K = 32 equals the main table's miso-wta")) << md;
  EXPECT_TRUE(contains(md, "K = 1 equals its regression")) << md;
  ASSERT_EQ(r.charts.size(), 2u);
  EXPECT_EQ(r.charts[0].first, "cartpole_cost_vs_K_ratio.svg");
  // Ablation: nostate = 0.8 x the warm start against miso-wta = 0.2 x: ratio 4 (both with the same wiggle).
  EXPECT_TRUE(contains(md, "| one-off | miso-wta |")) << md;
  EXPECT_TRUE(contains(md, "| 30.17 | 128.3 | 4.253 |")) << md;
  EXPECT_TRUE(contains(md, "one-off: the ablation run's warm start equals the main table's"));
  // Links are relative to the page: the folder is its sibling.
  const std::string base = d.substr(d.rfind('/') + 1);
  EXPECT_TRUE(contains(md, "(" + base + "/cartpole_one-off_single_argmin.svg)")) << md;

  write_paper_report(r, options_for(d));
  EXPECT_TRUE(exists(d + ".md"));
  EXPECT_TRUE(exists(d + "/cartpole_cost_vs_K_ratio.svg"));
  EXPECT_TRUE(exists(d + "/cartpole_cost_vs_K_ratio.csv"));
}

TEST(PaperReportPage, OrderingFailureIsReported) {
  const std::string d = fresh_dir("fails");
  // driving one-off single: the ensemble beats both MISO models.
  write_all(d, {{{"driving_one-off_single", "ensemble"}, scaled("one-off", 0.1, 0.1)}});
  const std::string md = build_paper_report(options_for(d)).markdown;
  EXPECT_TRUE(contains(md, "| driving | one-off | single | ")) << md;
  EXPECT_TRUE(contains(md, "Ordering here: **does not hold**: miso-wta 2.4 > ensemble 1.2 < regression 9.6 < warm-start 12")) << md;
}

TEST(PaperReportPage, MissingFileIsAnErrorNamingIt) {
  const std::string d = fresh_dir("missing");
  write_all(d);
  std::remove((d + "/reacher_sequential_multiple.json").c_str());
  expect_error([&] { build_paper_report(options_for(d)); }, {d + "/reacher_sequential_multiple.json", "missing", "--allow-missing"});
  Options o = options_for(d);
  o.allow_missing = true;
  const PaperReport r = build_paper_report(o);
  ASSERT_EQ(r.missing.size(), 1u);
  EXPECT_EQ(r.missing[0], d + "/reacher_sequential_multiple.json");
  EXPECT_TRUE(contains(r.markdown, "**Missing runs**"));
  EXPECT_TRUE(contains(r.markdown, "Not run: `" + d + "/reacher_sequential_multiple.json` is missing."));
  // The paper tables are never optional.
  o.paper_tables = d + "/no_such_tables.json";
  expect_error([&] { build_paper_report(o); }, {d + "/no_such_tables.json"});
}

TEST(PaperReportPage, MalformedOrForeignFilesAreRefused) {
  const std::string d = fresh_dir("malformed");
  write_all(d);
  const std::string f = d + "/cartpole_one-off_single.json";
  std::ofstream(f) << "{\"task\": \"cartpole\", \"rows\": [";
  expect_error([&] { build_paper_report(options_for(d)); }, {f, "not valid JSON"});
  std::ofstream(f) << R"({"benchmarks": []})";
  expect_error([&] { build_paper_report(options_for(d)); }, {f, "Google Benchmark"});
  // A value that is not a number, values of the wrong length, a missing field.
  json doc = report_json("cartpole", "one-off", "single", 32, json::array({row_json("warm-start", 1, {1, 2, 3, 4})}));
  doc["rows"][0]["values"][2] = "x";
  write_json(f, doc);
  expect_error([&] { build_paper_report(options_for(d)); }, {f, "values[2]"});
  doc["rows"][0]["values"] = {1, 2};
  write_json(f, doc);
  expect_error([&] { build_paper_report(options_for(d)); }, {f, "\"values\"", "n = 4"});
  doc["rows"][0].erase("mean");
  write_json(f, doc);
  expect_error([&] { build_paper_report(options_for(d)); }, {f, "'mean'"});
  // The wrong run under this name, or a method missing.
  write_json(f, report_json("reacher", "one-off", "single", 32, json::array({row_json("warm-start", 1, {1, 2, 3, 4})})));
  expect_error([&] { build_paper_report(options_for(d)); }, {f, "is a report of reacher, one-off, single", "cartpole"});
  write_json(f, report_json("cartpole", "one-off", "single", 32, json::array({row_json("warm-start", 1, {1, 2, 3, 4})})));
  expect_error([&] { build_paper_report(options_for(d)); }, {f, "no row for method 'warm-start-perturb'"});
  // A malformed sidecar too.
  write_all(d);
  std::ofstream(d + "/driving_sequential_single.run.json") << "{";
  expect_error([&] { build_paper_report(options_for(d)); }, {d + "/driving_sequential_single.run.json", "not valid JSON"});
}

// ---- the command

int run_cli(const std::string& args, std::string* out) {
  const std::string log = ::testing::TempDir() + "/paper_report_cli_" + std::to_string(::getpid()) + ".log";
  const int rc = std::system((std::string(MISO_BIN) + " paper-report " + args + " > " + log + " 2>&1").c_str());
  *out = read(log);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(PaperReportCli, WritesThePageAndRefusesBadInput) {
  const std::string d = fresh_dir("cli");
  write_all(d);
  std::string out;
  const std::string common = " --dir " + d + " --paper-tables " + repo_tables + " --out " + d + ".md";
  ASSERT_EQ(run_cli(common, &out), 0) << out;
  EXPECT_TRUE(contains(read(d + ".md"), "# MISO at the paper's scale: results"));
  EXPECT_TRUE(contains(read(d + ".md"), "build/bin/miso paper-report --dir " + d));
  std::remove((d + ".md").c_str());

  std::remove((d + "/driving_one-off_multiple.json").c_str());
  EXPECT_EQ(run_cli(common, &out), 2);
  EXPECT_TRUE(contains(out, d + "/driving_one-off_multiple.json")) << out;
  EXPECT_FALSE(exists(d + ".md"));  // nothing written
  EXPECT_EQ(run_cli(common + " --allow-missing", &out), 0) << out;
  EXPECT_TRUE(contains(out, "1 runs missing")) << out;
  std::remove((d + ".md").c_str());

  std::ofstream(d + "/driving_one-off_multiple.json") << "not json";
  EXPECT_EQ(run_cli(common + " --allow-missing", &out), 2);
  EXPECT_TRUE(contains(out, d + "/driving_one-off_multiple.json")) << out;
  EXPECT_TRUE(contains(out, "not valid JSON")) << out;
  EXPECT_FALSE(exists(d + ".md"));
}

}  // namespace
