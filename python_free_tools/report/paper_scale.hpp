// The paper-scale results page (issue #13, `miso paper-report`): reads the `miso eval` reports that
// python_free_tools/run_paper_scale_eval.sh writes (one per task, setting and mode, the cost-vs-K
// sweeps and the state-loss ablation) and the paper's published tables (a JSON file), and writes one
// Markdown page: per table each method's mean ± SE, its ratio to the warm start ± SE, the paper's
// number and ratio beside it, whether the paper's ordering holds, the sweep and the ablation.
//
// Ratios are paired where they can be: every method of a task sees the same test instances (one-off)
// and the same episode seeds (sequential), and eval's JSON keeps the per-instance / per-episode values,
// so the SE of a ratio of means r = mean(a) / mean(b) is the linearized (delta-method) SE of the paired
// samples, sd_i(a_i - r b_i) / (sqrt(n) |mean(b)|), which includes their covariance. Without values (or
// between files of different test sets) it falls back to the unpaired delta method.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "plot/svg.hpp"
#include "report/bench_json.hpp"

namespace miso::report::paper {

//! A ratio of means a / b with its standard error.
struct Ratio {
  double ratio = 0, se = 0;
  bool paired = false;       //!< se from paired values; false: the unpaired delta method on (mean, se)
  double se_clustered = -1;  //!< paired, with consecutive blocks of units (episodes) as clusters; < 0: not computed
};
//! Paired: a and b hold the same units in the same order. clusters > 1 (dividing n) also gives the
//! SE with the units split into that many equal consecutive blocks, each one cluster.
Ratio paired_ratio(const std::vector<double>& a, const std::vector<double>& b, int clusters = 0);
//! Unpaired delta method: |r| * sqrt((se_a / mean_a)^2 + (se_b / mean_b)^2).
Ratio delta_ratio(double mean_a, double se_a, double mean_b, double se_b);
//! Paired when both rows have values of one length and `pairable` (the same test set), else unpaired.
Ratio ratio_of(const CostRow& a, const CostRow& b, bool pairable, int clusters = 0);

//! mean(a) - mean(b) and its SE (paired: sd of a_i - b_i over sqrt(n); clustered like paired_ratio).
struct Difference {
  double mean = 0, se = 0;
  bool paired = false;
  double se_clustered = -1;
  double best_se() const { return se_clustered >= 0 ? se_clustered : se; }
};
Difference difference_of(const CostRow& a, const CostRow& b, bool pairable, int clusters = 0);

//! The paper's claim as a chain: MISO (the better of miso-wta and miso-mix) < ensemble < regression <
//! warm start. One step per adjacent pair.
struct OrderingStep {
  std::string lhs, rhs;
  double lhs_mean = 0, rhs_mean = 0;
  bool holds = false;  //!< lhs_mean < rhs_mean
  bool has_difference = false;
  Difference difference;  //!< lhs - rhs (here only; the paper publishes no spread)
};
struct Ordering {
  bool complete = false;  //!< every method of the chain was there
  bool holds = false;     //!< complete and every step holds
  std::string miso;       //!< miso-wta or miso-mix, whichever has the lower mean
  std::vector<OrderingStep> steps;
  std::vector<std::string> absent;  //!< methods of the chain that were missing
};
//! means(method) -> mean, or nothing; difference(lhs, rhs) -> the step's difference, or nothing.
Ordering ordering(const std::function<const double*(const std::string&)>& mean,
                  const std::function<bool(const std::string&, const std::string&, Difference&)>& difference = {});
//! "holds: miso-wta 0.83 < ensemble 3.55 < ..." / "does not hold: regression 19.56 > warm-start 13.48".
//! With differences: each step's lhs - rhs ± SE and whether every step is beyond two SE.
std::string ordering_text(const Ordering& o);

//! The paper's published tables (bench/results/paper_scale/paper_tables.json).
struct PaperTables {
  std::string source;
  std::vector<std::string> notes;
  //! mode -> task -> setting -> method -> published mean cost
  std::map<std::string, std::map<std::string, std::map<std::string, std::map<std::string, double>>>> tables;
  //! task -> setting -> name (miso-wta, miso-wta-nostate, regression, regression-nostate) -> mean
  std::map<std::string, std::map<std::string, std::map<std::string, double>>> ablation;
  //! the mean, or nullptr when the paper has no such cell
  const double* find(const std::string& mode, const std::string& task, const std::string& setting,
                     const std::string& method) const;
  //! As find, but a method with one candidate (warm-start, regression, oracle) in the multiple mode is the
  //! single-optimizer cell: with one candidate the two modes are the same. *from_single says when it was.
  const double* find_or_single(const std::string& mode, const std::string& task, const std::string& setting,
                               const std::string& method, bool* from_single = nullptr) const;
};
PaperTables parse_paper_tables(const nlohmann::json& doc, const std::string& where);
PaperTables read_paper_tables(const std::string& path);

struct Options {
  std::string dir = "bench/results/paper_scale";  //!< the run files (<run>.json, <run>.run.json, pictures)
  std::string paper_tables;                       //!< default: dir/paper_tables.json
  std::string out = "bench/results/paper_scale.md";
  bool allow_missing = false;                     //!< list missing runs on the page instead of failing
  std::string command;                            //!< the command that made the page (shown in its header)
};

struct PaperReport {
  std::string markdown;
  std::vector<std::pair<std::string, plot::LineChart>> charts;  //!< (file name in dir, chart)
  std::vector<std::string> missing;                             //!< run files that were not there
};

//! The runs the page expects, as file stems in dir: <task>_<setting>_<mode>, the sweeps
//! <task>_<setting>_single_cost_vs_K and the ablation driving_<setting>_single_nostate.
std::vector<std::string> expected_runs();

//! Reads and checks every run file and the paper tables, then builds the page. Throws miso::Error naming
//! the file when one is missing (unless allow_missing), not JSON, not an eval report, or not the run
//! its name says (task, setting, mode, methods).
PaperReport build_paper_report(const Options& o);
//! Writes the charts (SVG + CSV) into o.dir and the page at o.out, each atomically.
void write_paper_report(const PaperReport& r, const Options& o);

}  // namespace miso::report::paper
