// The paper-scale results page (see paper_scale.hpp).
#include "report/paper_scale.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>
#include <sys/stat.h>

#include "miso/atomic_file.hpp"
#include "miso/error.hpp"
#include "miso/initializer.hpp"
#include "report/format.hpp"

namespace miso::report::paper {

using nlohmann::json;

namespace {

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

// SE of the mean of z (sample standard deviation / sqrt(n), as eval's mean_and_se) and, with clusters > 1
// dividing n, the cluster-robust SE with consecutive equal blocks as clusters:
// sqrt(C / (C - 1) * sum_c (sum_{i in c} (z_i - mean))^2) / n.
void spread(const std::vector<double>& z, int clusters, double* se, double* se_clustered) {
  const size_t n = z.size();
  const double m = mean_of(z);
  double ss = 0;
  for (double x : z) ss += (x - m) * (x - m);
  *se = n > 1 ? std::sqrt(ss / double(n - 1)) / std::sqrt(double(n)) : 0.0;
  *se_clustered = -1;
  if (clusters > 1 && n > 0 && n % static_cast<size_t>(clusters) == 0) {
    const size_t per = n / static_cast<size_t>(clusters);
    double s2 = 0;
    for (size_t c = 0; c < static_cast<size_t>(clusters); ++c) {
      double t = 0;
      for (size_t i = c * per; i < (c + 1) * per; ++i) t += z[i] - m;
      s2 += t * t;
    }
    *se_clustered = std::sqrt(s2 * clusters / (clusters - 1.0)) / double(n);
  }
}

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

std::string fmt_se(double v) {  // two significant digits, no exponent for ordinary magnitudes
  char buf[64];
  if (std::abs(v) >= 100 && std::abs(v) < 1e7) std::snprintf(buf, sizeof buf, "%.0f", v);
  else std::snprintf(buf, sizeof buf, "%.2g", v);
  return buf;
}
std::string fmt_ratio(double v) {
  char buf[64];
  if (std::abs(v) >= 100) std::snprintf(buf, sizeof buf, "%.0f", v);
  else if (std::abs(v) >= 0.01 || v == 0) std::snprintf(buf, sizeof buf, "%.3f", v);
  else std::snprintf(buf, sizeof buf, "%.2g", v);
  return buf;
}
std::string duration(double s) {
  if (s < 120) return fmt_fixed(s, 1) + " s";
  if (s < 7200) return fmt_fixed(s / 60, 1) + " min";
  return fmt_fixed(s / 3600, 2) + " h";
}
std::string mean_se(double m, double se) { return fmt_number(m) + " ± " + fmt_se(se); }
std::string signed_number(double v) { return (v > 0 ? "+" : "") + fmt_number(v); }

const std::vector<std::string>& tasks() {
  static const std::vector<std::string> t{"cartpole", "reacher", "driving"};
  return t;
}
const std::vector<std::string>& settings() {
  static const std::vector<std::string> s{"one-off", "sequential"};
  return s;
}
const std::vector<std::string>& modes() {
  static const std::vector<std::string> m{"single", "multiple"};
  return m;
}
// The paper's methods: the built-in initializers (miso/initializer.hpp) in its tables' order; a
// program's own initializers have no row in the paper's tables.
const std::vector<std::string>& all_methods() {
  static const std::vector<std::string> m = builtin_initializer_names();
  return m;
}
const std::vector<std::string>& sweep_tasks() {
  static const std::vector<std::string> t{"cartpole", "driving"};
  return t;
}
// One candidate whatever K is (warm-start, regression, oracle): single and multiple optimizers agree.
bool single_candidate(const std::string& method) {
  return has_initializer(method) && initializer_candidates(find_initializer(method), 2) == 1;
}
std::string main_name(const std::string& task, const std::string& setting, const std::string& mode) {
  return task + "_" + setting + "_" + mode;
}
std::string sweep_name(const std::string& task, const std::string& setting) {
  return task + "_" + setting + "_single_cost_vs_K";
}
std::string ablation_name(const std::string& setting) { return "driving_" + setting + "_single_nostate"; }

double finite_number(const json& v, const std::string& where) {
  MISO_CHECK(v.is_number() && std::isfinite(v.get<double>()), where, " is not a finite number");
  return v.get<double>();
}

// One run: its eval report and the script's sidecar (<run>.run.json; null when absent).
struct Run {
  std::string name, path;
  bool present = false;
  EvalFile eval;
  json info;
  const CostRow* row(const std::string& method, int K = -1) const {
    for (const auto& r : eval.rows)
      if (r.method == method && (K < 0 || r.K == K)) return &r;
    return nullptr;
  }
  std::string info_text(const char* key, const std::string& fallback = "unknown") const {
    if (!info.is_object() || !info.contains(key)) return fallback;
    const json& v = info[key];
    if (v.is_string()) return v.get<std::string>();
    if (v.is_number_integer()) return std::to_string(v.get<long long>());
    if (v.is_number()) return fmt_number(v.get<double>());
    return fallback;
  }
  // One-off units are the instances of `episodes` consecutive episodes: the clusters of its SEs.
  int clusters() const { return eval.setting == "one-off" && eval.episodes > 1 ? eval.episodes : 0; }
};

// The same test set: same episodes and first seed (both known).
bool same_test_set(const Run& a, const Run& b) {
  return a.present && b.present && a.eval.episodes > 0 && a.eval.episodes == b.eval.episodes && a.eval.first_seed >= 0 &&
         a.eval.first_seed == b.eval.first_seed;
}

struct Loader {
  const Options& o;
  std::vector<std::string>& missing;

  Run load(const std::string& name, const std::string& task, const std::string& setting, const std::string& mode,
           const std::vector<std::string>& methods) {
    Run r;
    r.name = name;
    r.path = o.dir + "/" + name + ".json";
    if (!exists(r.path)) {
      MISO_CHECK(o.allow_missing, r.path, ": missing (the report of run '", name,
                 "'; python_free_tools/run_paper_scale_eval.sh writes it, --allow-missing lists missing runs on the page instead)");
      missing.push_back(r.path);
      return r;
    }
    InputFile in = read_input(r.path);  // names the path when unreadable, not JSON or not a report
    MISO_CHECK(!in.is_bench, r.path, ": is a Google Benchmark file, not a miso eval report");
    r.eval = std::move(in.eval);
    MISO_CHECK(r.eval.task == task && r.eval.setting == setting && r.eval.mode == mode, r.path, ": is a report of ",
               r.eval.task, ", ", r.eval.setting, ", ", r.eval.mode, ", but run '", name, "' is ", task, ", ", setting, ", ",
               mode);
    for (const auto& m : methods)
      MISO_CHECK(r.row(m) != nullptr, r.path, ": has no row for method '", m, "'");
    const std::string side = o.dir + "/" + name + ".run.json";
    if (exists(side)) {
      try {
        r.info = json::parse(read_file(side));
      } catch (const json::exception& e) {
        throw Error(side + ": not valid JSON (" + e.what() + ")");
      }
      MISO_CHECK(r.info.is_object(), side, ": not a JSON object");
    }
    r.present = true;
    return r;
  }
};

std::string link(const std::string& rel_dir, const std::string& file, const std::string& text) {
  return "[" + text + "](" + rel_dir + "/" + file + ")";
}

}  // namespace

// ---- arithmetic

Ratio paired_ratio(const std::vector<double>& a, const std::vector<double>& b, int clusters) {
  MISO_CHECK(a.size() == b.size() && !a.empty(), "paired_ratio: ", a.size(), " and ", b.size(), " values");
  Ratio r;
  const double ma = mean_of(a), mb = mean_of(b);
  r.ratio = ma / mb;
  r.paired = true;
  std::vector<double> z(a.size());
  for (size_t i = 0; i < a.size(); ++i) z[i] = (a[i] - r.ratio * b[i]) / std::abs(mb);
  spread(z, clusters, &r.se, &r.se_clustered);
  return r;
}

Ratio delta_ratio(double mean_a, double se_a, double mean_b, double se_b) {
  Ratio r;
  r.ratio = mean_a / mean_b;
  r.se = std::sqrt(se_a * se_a + r.ratio * r.ratio * se_b * se_b) / std::abs(mean_b);
  return r;
}

Ratio ratio_of(const CostRow& a, const CostRow& b, bool pairable, int clusters) {
  if (pairable && !a.values.empty() && a.values.size() == b.values.size()) return paired_ratio(a.values, b.values, clusters);
  return delta_ratio(a.mean, a.se, b.mean, b.se);
}

Difference difference_of(const CostRow& a, const CostRow& b, bool pairable, int clusters) {
  Difference d;
  if (pairable && !a.values.empty() && a.values.size() == b.values.size()) {
    std::vector<double> z(a.values.size());
    for (size_t i = 0; i < z.size(); ++i) z[i] = a.values[i] - b.values[i];
    d.mean = mean_of(z);
    d.paired = true;
    spread(z, clusters, &d.se, &d.se_clustered);
  } else {
    d.mean = a.mean - b.mean;
    d.se = std::sqrt(a.se * a.se + b.se * b.se);
  }
  return d;
}

// ---- ordering

Ordering ordering(const std::function<const double*(const std::string&)>& mean,
                  const std::function<bool(const std::string&, const std::string&, Difference&)>& difference) {
  Ordering o;
  const double* wta = mean("miso-wta");
  const double* mix = mean("miso-mix");
  if (wta && mix) o.miso = *mix < *wta ? "miso-mix" : "miso-wta";
  else if (wta) o.miso = "miso-wta";
  else if (mix) o.miso = "miso-mix";
  if (!wta) o.absent.push_back("miso-wta");
  if (!mix) o.absent.push_back("miso-mix");
  std::vector<std::string> chain{o.miso, "ensemble", "regression", "warm-start"};
  for (size_t i = 1; i < chain.size(); ++i)
    if (!mean(chain[i])) o.absent.push_back(chain[i]);
  o.complete = o.absent.empty();
  if (!o.complete) return o;
  o.holds = true;
  for (size_t i = 0; i + 1 < chain.size(); ++i) {
    OrderingStep s;
    s.lhs = chain[i];
    s.rhs = chain[i + 1];
    s.lhs_mean = *mean(s.lhs);
    s.rhs_mean = *mean(s.rhs);
    s.holds = s.lhs_mean < s.rhs_mean;
    if (difference) s.has_difference = difference(s.lhs, s.rhs, s.difference);
    o.holds = o.holds && s.holds;
    o.steps.push_back(s);
  }
  return o;
}

std::string ordering_text(const Ordering& o) {
  if (!o.complete) {
    std::string a;
    for (const auto& m : o.absent) a += (a.empty() ? "" : ", ") + m;
    return "cannot be checked (no " + a + ")";
  }
  std::string chain = o.steps[0].lhs + " " + fmt_number(o.steps[0].lhs_mean);
  for (const auto& s : o.steps)
    chain += std::string(s.holds ? " < " : (s.lhs_mean == s.rhs_mean ? " = " : " > ")) + s.rhs + " " + fmt_number(s.rhs_mean);
  std::string text = std::string(o.holds ? "**holds**: " : "**does not hold**: ") + chain;
  bool all_diff = true;
  for (const auto& s : o.steps) all_diff = all_diff && s.has_difference;
  if (all_diff) {
    std::string diffs, unclear;
    bool paired = true;
    for (const auto& s : o.steps) {
      diffs += (diffs.empty() ? "" : ", ") + signed_number(s.difference.mean) + " ± " + fmt_se(s.difference.best_se());
      paired = paired && s.difference.paired;
      if (std::abs(s.difference.mean) <= 2 * s.difference.best_se())
        unclear += (unclear.empty() ? "" : ", ") + s.lhs + " vs " + s.rhs;
    }
    text += std::string(" (differences") + (paired ? ", paired" : "") + ": " + diffs + "; " +
            (unclear.empty() ? "every step beyond 2 SE)" : "within 2 SE: " + unclear + ")");
  }
  return text;
}

// ---- the paper's tables

const double* PaperTables::find(const std::string& mode, const std::string& task, const std::string& setting,
                                const std::string& method) const {
  auto a = tables.find(mode);
  if (a == tables.end()) return nullptr;
  auto b = a->second.find(task);
  if (b == a->second.end()) return nullptr;
  auto c = b->second.find(setting);
  if (c == b->second.end()) return nullptr;
  auto d = c->second.find(method);
  return d == c->second.end() ? nullptr : &d->second;
}

const double* PaperTables::find_or_single(const std::string& mode, const std::string& task, const std::string& setting,
                                          const std::string& method, bool* from_single) const {
  if (from_single) *from_single = false;
  if (const double* v = find(mode, task, setting, method)) return v;
  if (mode == "multiple" && single_candidate(method)) {
    if (from_single) *from_single = true;
    return find("single", task, setting, method);
  }
  return nullptr;
}

PaperTables parse_paper_tables(const json& doc, const std::string& where) {
  MISO_CHECK(doc.is_object() && doc.contains("tables") && doc["tables"].is_object(), where,
             ": not a paper-tables file (no \"tables\" object)");
  PaperTables p;
  if (doc.contains("source")) {
    MISO_CHECK(doc["source"].is_string(), where, ": \"source\" is not a string");
    p.source = doc["source"].get<std::string>();
  }
  if (doc.contains("notes")) {
    MISO_CHECK(doc["notes"].is_array(), where, ": \"notes\" is not an array");
    for (const auto& n : doc["notes"]) {
      MISO_CHECK(n.is_string(), where, ": \"notes\" holds a non-string");
      p.notes.push_back(n.get<std::string>());
    }
  }
  auto level = [&](const json& v, const std::string& at) {
    MISO_CHECK(v.is_object(), where, ": ", at, " is not an object");
    return v.items();
  };
  for (const auto& [mode, by_task] : level(doc["tables"], "tables"))
    for (const auto& [task, by_setting] : level(by_task, "tables." + mode))
      for (const auto& [setting, by_method] : level(by_setting, "tables." + mode + "." + task))
        for (const auto& [method, v] : level(by_method, "tables." + mode + "." + task + "." + setting))
          p.tables[mode][task][setting][method] =
              finite_number(v, where + ": tables." + mode + "." + task + "." + setting + "." + method);
  if (doc.contains("ablation"))
    for (const auto& [task, by_setting] : level(doc["ablation"], "ablation"))
      for (const auto& [setting, by_name] : level(by_setting, "ablation." + task))
        for (const auto& [name, v] : level(by_name, "ablation." + task + "." + setting))
          p.ablation[task][setting][name] = finite_number(v, where + ": ablation." + task + "." + setting + "." + name);
  return p;
}

PaperTables read_paper_tables(const std::string& path) {
  const std::string bytes = read_file(path);
  json doc;
  try {
    doc = json::parse(bytes);
  } catch (const json::exception& e) {
    throw Error(path + ": not valid JSON (" + e.what() + ")");
  }
  return parse_paper_tables(doc, path);
}

// ---- the page

std::vector<std::string> expected_runs() {
  std::vector<std::string> r;
  for (const auto& t : tasks())
    for (const auto& s : settings())
      for (const auto& m : modes()) r.push_back(main_name(t, s, m));
  for (const auto& t : sweep_tasks())
    for (const auto& s : settings()) r.push_back(sweep_name(t, s));
  for (const auto& s : settings()) r.push_back(ablation_name(s));
  return r;
}

namespace {

struct Page {
  const Options& o;
  const PaperTables& paper;
  std::string rel;  // dir as seen from the page's folder
  std::map<std::string, Run> main;   // by run name
  std::map<std::string, Run> sweep;  // by run name
  std::map<std::string, Run> ablation;
  std::vector<std::string> missing;
  PaperReport rep;

  const Run* main_run(const std::string& t, const std::string& s, const std::string& m) const {
    auto it = main.find(main_name(t, s, m));
    return it != main.end() && it->second.present ? &it->second : nullptr;
  }

  Ordering here_ordering(const Run& r) const {
    return ordering(
        [&](const std::string& m) -> const double* {
          const CostRow* row = r.row(m);
          return row ? &row->mean : nullptr;
        },
        [&](const std::string& a, const std::string& b, Difference& d) {
          const CostRow *ra = r.row(a), *rb = r.row(b);
          if (!ra || !rb) return false;
          d = difference_of(*ra, *rb, true, r.clusters());
          return true;
        });
  }
  Ordering paper_ordering(const std::string& mode, const std::string& task, const std::string& setting) const {
    return ordering([&](const std::string& m) { return paper.find_or_single(mode, task, setting, m); });
  }

  void header(std::ostringstream& md) const {
    md << "# MISO at the paper's scale: results\n\n";
    md << "Issue #13: every method of the paper on cart-pole, reacher and driving, one-off and sequential, single and "
          "multiple optimizers, K = 32, with models of the paper's size; the paper's published numbers beside ours.\n\n";
    std::set<std::string> commits, cpus, threads, scripts, dirs, dates;
    double wall = 0;
    int with_info = 0, runs = 0;
    for (const auto* group : {&main, &sweep, &ablation})
      for (const auto& [name, r] : *group) {
        if (!r.present) continue;
        ++runs;
        if (!r.info.is_object()) continue;
        ++with_info;
        commits.insert(r.info_text("commit"));
        cpus.insert(r.info_text("cpu") + ", " + r.info_text("cores") + " cores");
        threads.insert("OMP_NUM_THREADS=" + r.info_text("omp_num_threads") + ", JOBS=" + r.info_text("jobs") +
                       ", MPI ranks " + r.info_text("mpi_np", "1"));
        scripts.insert(r.info_text("script_command"));
        dirs.insert(r.info_text("models_dir"));
        dates.insert(r.info_text("date_utc"));
        if (r.info.contains("wall_s") && r.info["wall_s"].is_number()) wall += r.info["wall_s"].get<double>();
      }
    auto joined = [](const std::set<std::string>& s) {
      std::string out;
      for (const auto& x : s) out += (out.empty() ? "" : "; ") + x;
      return out.empty() ? std::string("unknown") : out;
    };
    md << "- **This page:** `" << (o.command.empty() ? "miso paper-report" : o.command) << "` (reads the runs' JSON only). "
       << "**Runs and page:** `" << (scripts.empty() ? "python_free_tools/run_paper_scale_eval.sh" : joined(scripts))
       << "` (skips a run whose JSON exists and was made with the same episodes and model files; `FORCE=1` reruns all).\n";
    md << "- **Commit** of the runs: " << joined(commits) << ". **Machine:** " << joined(cpus) << "; " << joined(threads)
       << ". **Dates (UTC):** " << (dates.empty() ? "unknown" : *dates.begin() + " to " + *dates.rbegin())
       << ". **Sum of the runs' wall times:** " << duration(wall) << " (" << runs << " runs, " << with_info
       << " with a `.run.json`).\n";
    md << "- **Models:** `" << joined(dirs) << "/<task>/<method>[-K<K>].safetensors`; how they were trained: "
       << "`python_free_tools/models/TRAINING.md`. The sha256 of every file a run read is in its `<run>.run.json`"
       << model_consistency() << ".\n";
    md << "- **Episodes** (test seeds from 1000000, eval's default; the same for every method):";
    for (const auto& t : tasks()) {
      const Run* r = main_run(t, "one-off", "single");
      const Run* s = main_run(t, "sequential", "single");
      md << " " << t << " ";
      if (s) md << s->eval.episodes;
      else if (r) md << r->eval.episodes;
      else md << "?";
      if (r) md << " (one-off: " << r->row("warm-start")->n << " instances)";
      md << (t == tasks().back() ? ".\n" : ";");
    }
    md << "- **Paper:** " << (paper.source.empty() ? "spec/paper_results.md" : paper.source) << " (`"
       << rel << "/paper_tables.json`).";
    for (const auto& n : paper.notes) md << " " << n;
    md << "\n\n";
    md << "How to read the tables. Cost = the optimizer's objective J of the returned solution (spec/port.md, Metrics); "
          "one-off: mean ± SE over instances (every step of warm-start closed-loop test episodes); sequential: each "
          "method drives its own closed loop, mean over steps, then mean ± SE over episodes. **Ratio** = mean cost of the "
          "method / mean cost of the warm start, same task, setting and mode. Its SE is **paired**: every method sees "
          "the same instances (one-off) and episode seeds (sequential), and eval's JSON keeps each instance's / "
          "episode's cost, so SE = sd_i(a_i − r·b_i) / (√n · mean b) (the delta method for a ratio of two means of "
          "paired samples; it includes their covariance, which the independent formula r·√((SE_a/a)² + (SE_b/b)²) "
          "ignores, and is much smaller for correlated methods). A cell marked † had no per-unit values and uses the "
          "independent formula. One-off instances of one episode are consecutive steps of one closed loop, not "
          "independent: **by episode** is the SE of the ratio with each episode's instances as one cluster (larger, "
          "and the one to trust). **≤ WS**: share of instances (steps) where the method's final cost is not above the "
          "warm start's on the same instance. **Paper ratio** = the paper's method / the paper's warm start (multiple "
          "optimizers: warm start, regression and oracle have one candidate, so the single-optimizer cells stand for "
          "them, marked ¹). MISO* (-star: the warm start added as candidate 0, K + 1 candidates) is not in the paper. "
          "The paper's SEs are not transcribed, so its ratios have none. **Ordering**: the paper's claim MISO (the "
          "better of miso-wta and miso-mix) < ensemble < regression < warm start, on the means; the differences "
          "beside it are paired (one-off: SE by episode).\n\n";
  }

  std::string model_consistency() const {
    std::map<std::string, std::set<std::string>> sha;
    for (const auto* group : {&main, &sweep, &ablation})
      for (const auto& [name, r] : *group)
        if (r.present && r.info.is_object() && r.info.contains("models") && r.info["models"].is_object())
          for (const auto& [file, h] : r.info["models"].items())
            if (h.is_string()) sha[file].insert(h.get<std::string>());
    std::string differ;
    for (const auto& [file, hs] : sha)
      if (hs.size() > 1) differ += (differ.empty() ? "" : ", ") + file;
    if (sha.empty()) return " (no run recorded them)";
    if (differ.empty()) return "; every run that read a file read the same version of it";
    return "; **WARNING: runs read different versions of " + differ + "** (rerun with FORCE=1)";
  }

  void summary(std::ostringstream& md) const {
    md << "## Summary\n\n";
    md << "MISO = the better of miso-wta and miso-mix in that table. The paper's headline (sequential, single "
          "optimizer): MISO / warm start ≈ 0.07 cart-pole, 0.11 driving, 0.18 reacher.\n\n";
    md << "| task | setting | mode | MISO / warm start | paper | ensemble / warm start | paper | ordering here | paper |\n";
    md << "|---|---|---|---:|---:|---:|---:|---|---|\n";
    for (const auto& t : tasks())
      for (const auto& s : settings())
        for (const auto& m : modes()) {
          md << "| " << t << " | " << s << " | " << m << " | ";
          const Run* r = main_run(t, s, m);
          const Ordering po = paper_ordering(m, t, s);
          auto paper_ratio = [&](const std::string& method) {
            const double* a = paper.find_or_single(m, t, s, method);
            const double* w = paper.find_or_single(m, t, s, "warm-start");
            return a && w ? fmt_ratio(*a / *w) : std::string("—");
          };
          const std::string pm = po.miso.empty() ? "miso-wta" : po.miso;
          if (!r) {
            md << "not run | " << paper_ratio(pm) << " | not run | " << paper_ratio("ensemble") << " | not run | "
               << (po.complete ? (po.holds ? "holds" : "does not hold") : "—") << " |\n";
            continue;
          }
          const Ordering ho = here_ordering(*r);
          const CostRow* ws = r->row("warm-start");
          auto here_ratio = [&](const std::string& method) {
            const CostRow* a = r->row(method);
            const Ratio q = ratio_of(*a, *ws, true, r->clusters());
            return fmt_ratio(q.ratio) + " ± " + fmt_se(q.se_clustered >= 0 ? q.se_clustered : q.se) + (q.paired ? "" : " †");
          };
          md << here_ratio(ho.miso) << " (" << ho.miso << ") | " << paper_ratio(pm) << " (" << pm << ") | "
             << here_ratio("ensemble") << " | " << paper_ratio("ensemble") << " | "
             << (ho.holds ? "holds" : "does not hold") << " | " << (po.complete ? (po.holds ? "holds" : "does not hold") : "—")
             << " |\n";
        }
    md << "\nRatios here ± their paired SE (one-off: by episode). Details and every method below.\n\n";
  }

  void table(std::ostringstream& md, const std::string& t, const std::string& s, const std::string& m) const {
    const std::string name = main_name(t, s, m);
    md << "### " << t << ", " << s << ", " << m << " optimizer" << (m == "multiple" ? "s" : "");
    const Run* r = main_run(t, s, m);
    if (!r) {
      md << "\n\nNot run: `" << o.dir << "/" << name << ".json` is missing.\n\n";
      return;
    }
    md << " (" << r->eval.optimizer << ")\n\n";
    const bool one_off = s == "one-off";
    md << "| method | K | mean ± SE | ratio to warm start ± SE |" << (one_off ? " by episode |" : "")
       << " ≤ WS | paper | paper ratio |\n";
    md << "|---|---:|---:|---:|" << (one_off ? "---:|" : "") << "---:|---:|---:|\n";
    const CostRow* ws = r->row("warm-start");
    const double* pws = paper.find_or_single(m, t, s, "warm-start");
    for (const auto& method : all_methods()) {
      const CostRow* row = r->row(method);
      const Ratio q = ratio_of(*row, *ws, true, r->clusters());
      md << "| " << method << " | " << (row->candidates > 0 ? row->candidates : row->K) << " | " << mean_se(row->mean, row->se)
         << " | ";
      if (method == "warm-start") md << "1 |" << (one_off ? " — |" : "");
      else {
        md << fmt_ratio(q.ratio) << " ± " << fmt_se(q.se) << (q.paired ? "" : " †") << " |";
        if (one_off) md << " " << (q.se_clustered >= 0 ? fmt_se(q.se_clustered) : "—") << " |";
      }
      md << " " << (row->share_not_worse >= 0 ? fmt_fixed(100 * row->share_not_worse, 1) + " %" : "—") << " | ";
      bool from_single = false;
      const double* p = paper.find_or_single(m, t, s, method, &from_single);
      if (p) md << fmt_number(*p) << (from_single ? " ¹" : "") << " | " << (pws ? fmt_ratio(*p / *pws) : "—") << " |\n";
      else md << "— | — |\n";
    }
    md << "\nOrdering here: " << ordering_text(here_ordering(*r)) << ".  \n";
    md << "Paper: " << ordering_text(paper_ordering(m, t, s)) << ".  \n";
    md << "Which candidate Λ selected: " << link(rel, name + "_argmin.svg", "argmin heatmap") << " (numbers: "
       << link(rel, name + "_argmin.csv", "csv") << "); eval's table: " << link(rel, name + ".txt", name + ".txt") << ".\n\n";
  }

  void sweep_section(std::ostringstream& md) {
    md << "## Cost vs K (miso-wta, single optimizer)\n\n";
    md << "K = 1 is the regression model (a winner-takes-all loss over one candidate is the regression loss) unless a "
          "run's `k1_model` says `miso-wta-K1`; K = 2…16 are miso-wta-K<K>.safetensors, K = 32 miso-wta.safetensors. "
          "Ratio: to the warm start of the main single-optimizer table of the same setting (paired: the same test "
          "set).\n\n";
    for (const auto& t : sweep_tasks()) {
      md << "### " << t << "\n\n";
      const Run* sw[2] = {nullptr, nullptr};
      for (size_t i = 0; i < 2; ++i) {
        auto it = sweep.find(sweep_name(t, settings()[i]));
        if (it != sweep.end() && it->second.present) sw[i] = &it->second;
      }
      if (!sw[0] && !sw[1]) {
        md << "Not run: `" << o.dir << "/" << sweep_name(t, "one-off") << ".json` and `…" << sweep_name(t, "sequential")
           << ".json` are missing.\n\n";
        continue;
      }
      std::set<int> ks;
      for (const Run* r : sw)
        if (r)
          for (const auto& row : r->eval.rows) ks.insert(row.K);
      md << "| K | one-off mean ± SE | ratio ± SE (by episode) | sequential mean ± SE | ratio ± SE |\n|---:|---:|---:|---:|---:|\n";
      plot::LineChart c;
      c.title = t + ": miso-wta cost / warm-start cost vs K (single optimizer)";
      c.xlabel = "K (number of initial solutions)";
      c.ylabel = "mean cost / warm start (± SE)";
      c.log_x = true;
      plot::Series series[2];
      series[0].name = "one-off";
      series[1].name = "sequential";
      for (int K : ks) {
        md << "| " << K << " |";
        for (size_t i = 0; i < 2; ++i) {
          const CostRow* row = sw[i] ? sw[i]->row("miso-wta", K) : nullptr;
          const Run* base = main_run(t, settings()[i], "single");
          if (!row) {
            md << " — | — |";
            continue;
          }
          md << " " << mean_se(row->mean, row->se) << " |";
          if (!base) {
            md << " — |";
            continue;
          }
          const Ratio q = ratio_of(*row, *base->row("warm-start"), same_test_set(*sw[i], *base), sw[i]->clusters());
          const double se = q.se_clustered >= 0 ? q.se_clustered : q.se;
          md << " " << fmt_ratio(q.ratio) << " ± " << fmt_se(se) << (q.paired ? "" : " †") << " |";
          series[i].x.push_back(K);
          series[i].y.push_back(q.ratio);
          series[i].err.push_back(se);
        }
        md << "\n";
      }
      md << "\n";
      for (size_t i = 0; i < 2; ++i) {
        const Run* base = main_run(t, settings()[i], "single");
        if (!sw[i] || !base) continue;
        const CostRow* k32 = sw[i]->row("miso-wta", 32);
        const CostRow* m32 = base->row("miso-wta");
        const CostRow* k1 = sw[i]->row("miso-wta", 1);
        const CostRow* reg = base->row("regression");
        const bool same = same_test_set(*sw[i], *base);
        auto equal = [&](const CostRow* a, const CostRow* b) {
          return a && b && (a->values.empty() ? a->mean == b->mean : a->values == b->values);
        };
        md << "- " << settings()[i] << ": K = 32 " << (same && equal(k32, m32) ? "equals" : "**differs from**")
           << " the main table's miso-wta (same model and test set: expected equal)";
        if (sw[i]->info_text("k1_model", "regression") == "regression")
          md << "; K = 1 " << (same && equal(k1, reg) ? "equals" : "**differs from**") << " its regression";
        md << ".\n";
      }
      for (auto& s : series)
        if (!s.x.empty()) c.series.push_back(s);
      const std::string chart = t + "_cost_vs_K_ratio.svg";
      if (!c.series.empty()) {
        rep.charts.emplace_back(chart, c);
        md << "\nCharts: " << link(rel, chart, "ratio to the warm start vs K") << " (this page's);";
      }
      std::string eval_charts;
      for (size_t i = 0; i < 2; ++i)
        if (sw[i])
          eval_charts += (eval_charts.empty() ? " " : "; ") + link(rel, sw[i]->name + ".svg", settings()[i] + " cost vs K") +
                         " and " + link(rel, sw[i]->name + "-argmin.svg", "argmin at K = 32");
      md << (c.series.empty() ? "\nCharts:" : "") << eval_charts << " (eval's).\n\n";
    }
  }

  void ablation_section(std::ostringstream& md) const {
    md << "## State-loss ablation (driving, single optimizer)\n\n";
    md << "The same architecture trained with the state-loss weight 0 (`-nostate`) against the paper-scale model "
          "(with the state loss), on the same test set. Ratio without / with: paired (one-off: SE by episode).\n\n";
    md << "| setting | model | with state loss | without | without / with ± SE | without / warm start | paper with | "
          "paper without | paper without / with |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n";
    std::vector<std::string> notes;
    for (const auto& s : settings()) {
      auto it = ablation.find(ablation_name(s));
      const Run* without = it != ablation.end() && it->second.present ? &it->second : nullptr;
      const Run* with = main_run("driving", s, "single");
      for (const std::string model : {"miso-wta", "regression"}) {
        const CostRow* wo = without ? without->row(model) : nullptr;
        if (model == "regression" && !wo) continue;  // regression-nostate is optional
        const CostRow* wi = with ? with->row(model) : nullptr;
        md << "| " << s << " | " << model << " | " << (wi ? mean_se(wi->mean, wi->se) : "not run") << " | "
           << (wo ? mean_se(wo->mean, wo->se) : "not run") << " | ";
        if (wo && wi) {
          const Ratio q = ratio_of(*wo, *wi, same_test_set(*without, *with), without->clusters());
          md << fmt_ratio(q.ratio) << " ± " << fmt_se(q.se_clustered >= 0 ? q.se_clustered : q.se) << (q.paired ? "" : " †");
        } else {
          md << "—";
        }
        md << " | ";
        if (wo) {
          const Ratio q = ratio_of(*wo, *without->row("warm-start"), true, without->clusters());
          md << fmt_ratio(q.ratio) << " ± " << fmt_se(q.se_clustered >= 0 ? q.se_clustered : q.se);
        } else {
          md << "—";
        }
        auto p = [&](const std::string& k) -> const double* {
          auto a = paper.ablation.find("driving");
          if (a == paper.ablation.end()) return nullptr;
          auto b = a->second.find(s);
          if (b == a->second.end()) return nullptr;
          auto c = b->second.find(k);
          return c == b->second.end() ? nullptr : &c->second;
        };
        const double *pw = p(model), *pn = p(model + "-nostate");
        md << " | " << (pw ? fmt_number(*pw) : "—") << " | " << (pn ? fmt_number(*pn) : "—") << " | "
           << (pw && pn ? fmt_ratio(*pn / *pw) : "—") << " |\n";
      }
      if (without && with) {
        const CostRow *a = without->row("warm-start"), *b = with->row("warm-start");
        const bool same = same_test_set(*without, *with) && a->values == b->values;
        notes.push_back(s + ": the ablation run's warm start " + (same ? "equals" : "**differs from**") +
                        " the main table's (same test set: expected equal).");
      }
      if (!without) notes.push_back(s + ": not run (`" + o.dir + "/" + ablation_name(s) + ".json` is missing).");
    }
    md << "\n";
    for (const auto& n : notes) md << "- " << n << "\n";
    md << "\n";
  }

  void runs_section(std::ostringstream& md) const {
    md << "## Runs\n\n| run | episodes | units (n) | wall time | date (UTC) | commit | threads |\n"
          "|---|---:|---:|---:|---|---|---|\n";
    std::map<std::string, std::map<std::string, std::vector<std::string>>> files;  // file -> sha -> runs
    for (const auto& name : expected_runs()) {
      const Run* r = nullptr;
      for (const auto* group : {&main, &sweep, &ablation})
        if (auto it = group->find(name); it != group->end()) r = &it->second;
      if (!r || !r->present) {
        md << "| " << name << " | missing | | | | | |\n";
        continue;
      }
      if (r->info.is_object() && r->info.contains("models") && r->info["models"].is_object())
        for (const auto& [file, h] : r->info["models"].items())
          files[file][h.is_string() ? h.get<std::string>() : "?"].push_back(name);
      const bool timed = r->info.is_object() && r->info.contains("wall_s") && r->info["wall_s"].is_number();
      md << "| " << link(rel, name + ".json", name) << " | " << r->eval.episodes << " | " << r->eval.rows.front().n << " | "
         << (timed ? duration(r->info["wall_s"].get<double>()) : "?") << " | " << r->info_text("date_utc", "?") << " | "
         << r->info_text("commit", "?") << " | " << r->info_text("omp_num_threads", "?") << " OMP × "
         << r->info_text("jobs", "?") << " jobs |\n";
    }
    md << "\nEach run's exact command is in its `" << rel << "/<run>.run.json` (`command`), eval's progress in "
          "`<run>.log`.\n\n";
    if (files.empty()) return;
    md << "Model files read (sha256, first 16 hex digits):\n\n| file | sha256 | runs |\n|---|---|---:|\n";
    for (const auto& [file, by_sha] : files)
      for (const auto& [sha, runs] : by_sha)
        md << "| " << cell(file) << " | `" << sha.substr(0, 16) << "`" << (by_sha.size() > 1 ? " **(differs)**" : "")
           << " | " << runs.size() << " |\n";
    md << "\n";
  }
};

}  // namespace

PaperReport build_paper_report(const Options& o) {
  const PaperTables paper = read_paper_tables(o.paper_tables.empty() ? o.dir + "/paper_tables.json" : o.paper_tables);
  Page p{o, paper, {}, {}, {}, {}, {}, {}};
  namespace fs = std::filesystem;
  const fs::path out_dir = fs::absolute(fs::path(o.out)).lexically_normal().parent_path();
  p.rel = fs::absolute(fs::path(o.dir)).lexically_normal().lexically_proximate(out_dir).generic_string();
  if (!p.rel.empty() && p.rel.back() == '/') p.rel.pop_back();
  if (p.rel.empty()) p.rel = ".";
  Loader load{o, p.missing};
  for (const auto& t : tasks())
    for (const auto& s : settings())
      for (const auto& m : modes()) p.main[main_name(t, s, m)] = load.load(main_name(t, s, m), t, s, m, all_methods());
  for (const auto& t : sweep_tasks())
    for (const auto& s : settings()) p.sweep[sweep_name(t, s)] = load.load(sweep_name(t, s), t, s, "single", {"miso-wta"});
  for (const auto& s : settings())
    p.ablation[ablation_name(s)] = load.load(ablation_name(s), "driving", s, "single", {"warm-start", "miso-wta"});
  std::ostringstream md;
  p.header(md);
  if (!p.missing.empty()) {
    md << "**Missing runs** (this page is partial; `--allow-missing`):";
    for (const auto& m : p.missing) md << " `" << m << "`";
    md << "\n\n";
  }
  p.summary(md);
  for (const auto& t : tasks()) {
    md << "## " << t << "\n\n";
    for (const auto& s : settings())
      for (const auto& m : modes()) p.table(md, t, s, m);
  }
  p.sweep_section(md);
  p.ablation_section(md);
  p.runs_section(md);
  p.rep.markdown = md.str();
  p.rep.missing = p.missing;
  return p.rep;
}

void write_paper_report(const PaperReport& r, const Options& o) {
  for (const auto& [name, chart] : r.charts) plot::write_chart(o.dir + "/" + name, chart);
  write_file_atomic(o.out, r.markdown);
}

}  // namespace miso::report::paper
