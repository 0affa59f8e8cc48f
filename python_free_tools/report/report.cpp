// Markdown and charts of the scaling-in-K report (see report.hpp).
#include "report/report.hpp"

#include <algorithm>
#include <map>
#include <set>
#include <sstream>

#include "miso/atomic_file.hpp"
#include "miso/error.hpp"
#include "report/format.hpp"

namespace miso::report {

namespace {

struct Row {
  int file = 0;
  const Measurement* m = nullptr;
  std::string machine;  //!< "2-core" from the file's num_cpus ("#<file>" without it): files of one machine share a series
};

bool is_rate(const std::string& k) {
  return k == "FLOPS" || (k.size() > 2 && k.compare(k.size() - 2, 2, "/s") == 0) ||
         (k.size() > 11 && k.compare(k.size() - 11, 11, "_per_second") == 0);
}

std::string fmt_counter(const std::string& k, double v) { return is_rate(k) ? fmt_rate(v) : fmt_number(v); }

std::vector<std::string> ops_in_order(const std::vector<Row>& rows) {
  std::vector<std::string> ops;
  for (const auto& r : rows)
    if (std::find(ops.begin(), ops.end(), r.m->op) == ops.end()) ops.push_back(r.m->op);
  return ops;
}

// Series name: backend, the machine when the same backend+op ran on several, other args.
std::string series_name(const Row& r, bool tag_machine, const std::vector<std::string>& skip) {
  std::string s = r.m->backend.empty() ? r.m->op : r.m->backend;
  if (tag_machine) s += " " + r.machine;
  const std::string a = r.m->args_text(skip);
  return a.empty() ? s : s + " " + a;
}

// One chart of y(m) against the argument `x_arg` for every row of op (series per other arguments).
plot::LineChart sweep_chart(const std::vector<Row>& rows, const std::string& op,
                            const std::string& x_arg, bool throughput) {
  plot::LineChart c;
  c.log_x = c.log_y = true;
  c.xlabel = x_arg;
  c.ylabel = throughput ? "problems per second (B / time)" : "wall time per call (ms, mean ± sd)";
  c.title = op + (throughput ? ": throughput vs " : ": latency vs ") + x_arg;
  std::map<std::string, std::set<std::string>> machines_of_backend;
  std::set<std::string> names;
  std::set<int64_t> ks;
  for (const auto& r : rows)
    if (r.m->op == op && r.m->arg(x_arg) >= 0) {
      machines_of_backend[r.m->backend].insert(r.machine);
      names.insert(r.m->backend + r.machine + r.m->args_text({x_arg}));
      if (r.m->arg("K") >= 0) ks.insert(r.m->arg("K"));
    }
  // A legend beyond about a dozen entries is unreadable: keep four K values (ends and two between).
  std::set<int64_t> keep_k = ks;
  if (names.size() > 12 && x_arg != "K" && ks.size() > 4) {
    const std::vector<int64_t> v(ks.begin(), ks.end());
    const size_t n = v.size();
    keep_k = {v[0], v[n / 3], v[2 * n / 3], v[n - 1]};
    c.title += " (K thinned to 4 values)";
  }
  std::map<std::string, size_t> index;
  for (const auto& r : rows) {
    if (r.m->op != op || !r.m->error.empty() || r.m->arg(x_arg) < 0) continue;
    if (r.m->arg("K") >= 0 && !keep_k.count(r.m->arg("K"))) continue;
    double y = r.m->time_ns / 1e6, e = r.m->has_spread() ? r.m->stddev_ns / 1e6 : 0;
    if (throughput) {  // B / time: the same measure for every benchmark and backend, whatever it counts as items
      const int64_t B = r.m->arg("B");
      if (B <= 0 || r.m->time_ns <= 0) continue;
      y = double(B) * 1e9 / r.m->time_ns, e = 0;
    }
    const std::string name = series_name(r, machines_of_backend[r.m->backend].size() > 1, {x_arg});
    if (!index.count(name)) {
      index[name] = c.series.size();
      plot::Series s;
      s.name = name;
      c.series.push_back(s);
    }
    auto& s = c.series[index[name]];
    s.x.push_back(static_cast<double>(r.m->arg(x_arg)));
    s.y.push_back(y);
    s.err.push_back(e);
  }
  for (auto& s : c.series) {  // files need not list the points in order of x
    std::vector<size_t> idx(s.x.size());
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return s.x[a] < s.x[b]; });
    plot::Series t = s;
    for (size_t i = 0; i < idx.size(); ++i) t.x[i] = s.x[idx[i]], t.y[i] = s.y[idx[i]], t.err[i] = s.err[idx[i]];
    s = t;
  }
  return c;
}

size_t distinct_values(const std::vector<Row>& rows, const std::string& op, const std::string& arg) {
  std::set<int64_t> v;
  for (const auto& r : rows)
    if (r.m->op == op && r.m->arg(arg) >= 0) v.insert(r.m->arg(arg));
  return v.size();
}

void sources_section(std::ostringstream& md, const std::vector<BenchFile>& benches, const std::vector<EvalFile>& evals) {
  md << "## Sources\n\n";
  for (size_t i = 0; i < benches.size(); ++i) {
    const auto& f = benches[i];
    md << "- #" << i + 1 << " `" << f.path << "`: " << context_line(f.context) << "\n";
    if (f.context.contains("command") && f.context["command"].is_string())
      md << "  command: `" << f.context["command"].get<std::string>() << "`\n";
    if (f.context.contains("note") && f.context["note"].is_string()) md << "  note: " << f.context["note"].get<std::string>() << "\n";
  }
  for (const auto& e : evals)
    md << "- `" << e.path << "`: miso eval, " << e.task << ", " << e.setting << ", " << e.mode << " (" << e.optimizer << ")\n";
  md << "\nTimes are wall time per call: the mean over the repetitions ± their sample standard deviation; "
        "a row with 1 run is a single measurement with no spread.\n\n";
}

void ensemble_section(std::ostringstream& md, Report& rep, const std::vector<Row>& rows, const ReportOptions& o) {
  plot::LineChart chart;
  chart.title = "multi-output model vs ensemble of K models";
  chart.xlabel = "K";
  chart.ylabel = "wall time per call (ms)";
  chart.log_x = chart.log_y = true;
  std::ostringstream tables;
  for (const auto& ens_op : ops_in_order(rows)) {
    const size_t at = ens_op.find("ensemble");
    if (at == std::string::npos) continue;
    std::string multi_op = ens_op;
    multi_op.replace(at, 8, "multi");
    // (machine, backend) having the ensemble op: files of one machine (e.g. a run split by B) form one table
    std::vector<std::pair<std::string, std::string>> fb;
    for (const auto& r : rows)
      if (r.m->op == ens_op && std::find(fb.begin(), fb.end(), std::make_pair(r.machine, r.m->backend)) == fb.end())
        fb.emplace_back(r.machine, r.m->backend);
    for (const auto& [machine, backend] : fb) {
      auto find = [&](const std::string& op, int64_t B, int64_t K) -> const Measurement* {
        for (const auto& r : rows)
          if (r.machine == machine && r.m->backend == backend && r.m->op == op && r.m->arg("B") == B && r.m->arg("K") == K && r.m->error.empty())
            return r.m;
        return nullptr;
      };
      std::set<int64_t> Bs, Ks;
      for (const auto& r : rows)
        if (r.machine == machine && r.m->backend == backend && r.m->op == ens_op) Bs.insert(r.m->arg("B")), Ks.insert(r.m->arg("K"));
      bool any = false;
      for (int64_t K : Ks)
        for (int64_t B : Bs) any = any || (find(multi_op, B, K) && find(ens_op, B, K));
      if (!any) continue;
      tables << "### " << backend << ": `" << multi_op << "` vs `" << ens_op << "` (" << machine << " machine)\n\n| K |";
      for (int64_t B : Bs) tables << " B=" << B << " multi | B=" << B << " ensemble | ratio |";
      tables << "\n|---:|";
      for (size_t i = 0; i < Bs.size(); ++i) tables << "---:|---:|---:|";
      tables << "\n";
      for (int64_t K : Ks) {
        tables << "| " << K << " |";
        for (int64_t B : Bs) {
          const Measurement *a = find(multi_op, B, K), *b = find(ens_op, B, K);
          tables << " " << (a ? fmt_time(a->time_ns, a->has_spread() ? a->stddev_ns : -1) : "—") << " | "
                 << (b ? fmt_time(b->time_ns, b->has_spread() ? b->stddev_ns : -1) : "—") << " | "
                 << (a && b ? fmt_fixed(b->time_ns / a->time_ns, 2) + "×" : "—") << " |";
        }
        tables << "\n";
      }
      tables << "\nratio = ensemble time / multi-output time.\n\n";
      static const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"};
      for (int64_t B : Bs)
        for (int pass = 0; pass < 2; ++pass) {
          plot::Series s;
          s.color = colors[(chart.series.size() / 2) % 6];  // multi and ensemble of one B share a color
          s.name = backend + (fb.size() > 1 && backend == "cpu" ? " " + machine : std::string()) + (pass ? " ensemble" : " multi") + " B=" + std::to_string(B);
          s.dashed = pass == 1;
          for (int64_t K : Ks)
            if (const Measurement* m = find(pass ? ens_op : multi_op, B, K)) {
              s.x.push_back(double(K));
              s.y.push_back(m->time_ns / 1e6);
            }
          if (!s.x.empty()) chart.series.push_back(s);
        }
    }
  }
  if (chart.series.empty()) return;
  const std::string file = o.chart_prefix + "miso_vs_ensemble.svg";
  md << "## Multi-output (MISO) vs ensemble inference\n\n![](" << file << ")\n\n" << tables.str();
  rep.charts.emplace_back(file, chart);
}

// CPU vs other backends over rows whose (op, args) match; "" when no op ran on both.
std::string backend_table(const std::vector<Row>& rows) {
  std::vector<std::pair<std::string, std::string>> keys;
  std::map<std::pair<std::string, std::string>, std::map<std::string, const Measurement*>> by;
  std::set<std::string> backends;
  for (const auto& r : rows) {
    if (!r.m->error.empty() || r.m->backend.empty()) continue;
    const auto key = std::make_pair(r.m->op, r.m->args_text());
    if (!by.count(key)) keys.push_back(key);
    auto& slot = by[key][r.m->backend];
    if (!slot) slot = r.m;  // the first file given wins
    backends.insert(r.m->backend);
  }
  std::vector<std::string> others;
  for (const auto& b : backends)
    if (b != "cpu") others.push_back(b);
  std::ostringstream t;
  t << "| op | args | cpu |";
  for (const auto& b : others) t << " " << b << " | cpu / " << b << " |";
  t << "\n|---|---|---:|";
  for (size_t i = 0; i < others.size(); ++i) t << "---:|---:|";
  t << "\n";
  int n = 0;
  for (const auto& key : keys) {
    const auto& m = by[key];
    if (!m.count("cpu")) continue;
    bool other = false;
    for (const auto& b : others) other = other || m.count(b);
    if (!other) continue;
    ++n;
    const Measurement* c = m.at("cpu");
    t << "| " << key.first << " | " << key.second << " | " << fmt_time(c->time_ns) << " |";
    for (const auto& b : others) {
      const auto it = m.find(b);
      if (it == m.end()) t << " — | — |";
      else t << " " << fmt_time(it->second->time_ns) << " | " << fmt_number(c->time_ns / it->second->time_ns) << "× |";
    }
    t << "\n";
  }
  return n ? t.str() : std::string();
}

// Same-machine tables (a file holding CPU twins of its GPU benchmarks), then the CPU of CPU-only
// files against the other backends of the other files (different machines).
void backend_section(std::ostringstream& md, const std::vector<Row>& rows, size_t files) {
  md << "## CPU vs other backends\n\n";
  std::vector<std::set<std::string>> backends(files);
  for (const auto& r : rows) backends[r.file].insert(r.m->backend);
  bool any = false;
  std::vector<Row> cpu_only, others;
  std::string cpu_files, other_files;
  for (size_t f = 0; f < files; ++f) {
    std::vector<Row> sub;
    for (const auto& r : rows)
      if (r.file == static_cast<int>(f)) sub.push_back(r);
    const bool mixed = backends[f].count("cpu") && backends[f].size() >= 2;
    if (mixed) {
      const std::string t = backend_table(sub);
      if (!t.empty()) {
        md << "### Same machine (file #" << f + 1 << ")\n\n" << t << "\n";
        any = true;
      }
    }
    if (backends[f].size() == 1 && backends[f].count("cpu")) {
      cpu_only.insert(cpu_only.end(), sub.begin(), sub.end());
      cpu_files += (cpu_files.empty() ? "#" : ", #") + std::to_string(f + 1);
    } else {
      bool has_other = false;
      for (const auto& r : sub)
        if (r.m->backend != "cpu") others.push_back(r), has_other = true;
      if (has_other) other_files += (other_files.empty() ? "#" : ", #") + std::to_string(f + 1);
    }
  }
  if (!cpu_only.empty() && !others.empty()) {
    std::vector<Row> both = cpu_only;
    both.insert(both.end(), others.begin(), others.end());
    const std::string t = backend_table(both);
    if (!t.empty()) {
      md << "### CPU of file " << cpu_files << " vs the other backends of file " << other_files << " (different machines)\n\n" << t << "\n";
      any = true;
    }
  }
  if (any) md << "Means; cpu / X > 1: X is faster.\n\n";
  else md << "No benchmark of these files ran on the CPU and another backend with the same op name and arguments.\n\n";
}

void chart_sections(std::ostringstream& md, Report& rep, const std::vector<Row>& rows, const ReportOptions& o) {
  std::ostringstream lat, thr;
  for (const auto& op : ops_in_order(rows)) {
    if (distinct_values(rows, op, "K") >= 2) {
      const std::string file = o.chart_prefix + "latency_vs_K_" + op + ".svg";
      rep.charts.emplace_back(file, sweep_chart(rows, op, "K", false));
      lat << "- `" << op << "`: ![](" << file << ")\n";
    }
    if (distinct_values(rows, op, "B") >= 2) {
      plot::LineChart c = sweep_chart(rows, op, "B", true);
      if (c.series.empty()) continue;
      const std::string file = o.chart_prefix + "throughput_vs_B_" + op + ".svg";
      rep.charts.emplace_back(file, c);
      thr << "- `" << op << "`: ![](" << file << ")\n";
    }
  }
  if (!lat.str().empty()) md << "## Latency vs K\n\nOne series per backend and fixed other arguments.\n\n" << lat.str() << "\n";
  if (!thr.str().empty()) md << "## Throughput vs B\n\nProblems (samples) per second = B / wall time per call, comparable across benchmarks and backends.\n\n" << thr.str() << "\n";
}

void tables_section(std::ostringstream& md, const std::vector<BenchFile>& benches) {
  md << "## All benchmarks\n\n";
  for (size_t f = 0; f < benches.size(); ++f) {
    std::vector<std::string> families;
    for (const auto& m : benches[f].runs) {
      const std::string fam = m.name.substr(0, m.name.find('/'));
      if (std::find(families.begin(), families.end(), fam) == families.end()) families.push_back(fam);
    }
    for (const auto& fam : families) {
      std::vector<const Measurement*> ms;
      std::vector<std::string> arg_keys, counter_keys;
      bool labels = false;
      for (const auto& m : benches[f].runs) {
        if (m.name.substr(0, m.name.find('/')) != fam) continue;
        ms.push_back(&m);
        for (const auto& a : m.args)
          if (std::find(arg_keys.begin(), arg_keys.end(), a.first) == arg_keys.end()) arg_keys.push_back(a.first);
        for (const auto& c : m.counters)
          if (c.first != "items_per_second" && std::find(counter_keys.begin(), counter_keys.end(), c.first) == counter_keys.end())
            counter_keys.push_back(c.first);
        labels = labels || !m.label.empty();
      }
      md << "### `" << fam << "` (file #" << f + 1 << ")\n\n|";
      for (const auto& k : arg_keys) md << " " << k << " |";
      md << " time | runs | items/s |";
      for (const auto& k : counter_keys) md << " " << cell(k) << " |";
      if (labels) md << " label |";
      md << "\n|";
      for (size_t i = 0; i < arg_keys.size() + 3 + counter_keys.size(); ++i) md << "---:|";
      if (labels) md << "---|";
      md << "\n";
      for (const Measurement* m : ms) {
        md << "|";
        for (const auto& k : arg_keys) {
          const int64_t v = m->arg(k, INT64_MIN);
          md << " " << (v == INT64_MIN ? std::string() : std::to_string(v)) << " |";
        }
        if (!m->error.empty()) {
          md << " error: " << cell(m->error) << " | | |";
          for (size_t i = 0; i < counter_keys.size(); ++i) md << " |";
        } else {
          md << " " << fmt_time(m->time_ns, m->has_spread() ? m->stddev_ns : -1) << " | " << m->runs << " | ";
          const auto it = m->counters.find("items_per_second");
          md << (it == m->counters.end() ? "" : fmt_rate(it->second)) << " |";
          for (const auto& k : counter_keys) {
            const auto c = m->counters.find(k);
            md << " " << (c == m->counters.end() ? "" : fmt_counter(k, c->second)) << " |";
          }
        }
        if (labels) md << " " << cell(m->label) << " |";
        md << "\n";
      }
      md << "\n";
    }
  }
}

void cost_section(std::ostringstream& md, Report& rep, const std::vector<EvalFile>& evals, const ReportOptions& o) {
  if (evals.empty()) return;
  md << "## Cost vs K (miso eval)\n\nMean optimizer objective J ± standard error over the evaluated instances.\n\n";
  for (size_t e = 0; e < evals.size(); ++e) {
    const auto& f = evals[e];
    std::vector<std::string> methods;
    std::vector<int> Ks;
    for (const auto& r : f.rows) {
      if (std::find(methods.begin(), methods.end(), r.method) == methods.end()) methods.push_back(r.method);
      if (std::find(Ks.begin(), Ks.end(), r.K) == Ks.end()) Ks.push_back(r.K);
    }
    std::sort(Ks.begin(), Ks.end());
    auto find = [&](const std::string& method, int K) -> const CostRow* {
      for (const auto& r : f.rows)
        if (r.method == method && r.K == K) return &r;
      return nullptr;
    };
    md << "### " << f.task << ", " << f.setting << ", " << f.mode << " (" << f.optimizer << "), `" << f.path << "`\n\n| method |";
    for (int K : Ks) md << " K=" << K << " |";
    md << "\n|---|";
    for (size_t i = 0; i < Ks.size(); ++i) md << "---:|";
    md << "\n";
    plot::LineChart c;
    c.title = f.task + " (" + f.setting + ", " + f.mode + "): mean cost vs K";
    c.xlabel = "K (number of initial solutions)";
    c.ylabel = "mean cost J (± SE)";
    c.log_x = true;
    for (const auto& method : methods) {
      md << "| " << method << " |";
      plot::Series s;
      s.name = method;
      for (int K : Ks) {
        const CostRow* r = find(method, K);
        md << " " << (r ? fmt_number(r->mean) + " ± " + fmt_number(r->se) : "—") << " |";
        if (r) s.x.push_back(K), s.y.push_back(r->mean), s.err.push_back(r->se);
      }
      md << "\n";
      c.series.push_back(s);
    }
    md << "\n";
    if (Ks.size() >= 2) {
      const std::string file = o.chart_prefix + "cost_vs_K_" + f.task + "_" + f.setting + "_" + f.mode +
                               (evals.size() > 1 ? "_" + std::to_string(e + 1) : "") + ".svg";
      rep.charts.emplace_back(file, c);
      md << "![](" << file << ")\n\n";
    }
  }
}

}  // namespace

Report build_report(const std::vector<BenchFile>& benches, const std::vector<EvalFile>& evals, const ReportOptions& o) {
  MISO_CHECK(!benches.empty() || !evals.empty(), "bench-report: no input files");
  std::vector<Row> rows;
  for (size_t f = 0; f < benches.size(); ++f)
    for (const auto& m : benches[f].runs) {
      const auto& c = benches[f].context;
      const std::string machine = c.contains("num_cpus") && c["num_cpus"].is_number_integer()
                                      ? std::to_string(c["num_cpus"].get<int>()) + "-core"
                                      : "#" + std::to_string(f + 1);
      rows.push_back({static_cast<int>(f), &m, machine});
    }
  Report rep;
  std::ostringstream md;
  md << "# " << o.title << "\n\n";
  sources_section(md, benches, evals);
  ensemble_section(md, rep, rows, o);
  backend_section(md, rows, benches.size());
  chart_sections(md, rep, rows, o);
  cost_section(md, rep, evals, o);
  tables_section(md, benches);
  int errors = 0;
  for (const auto& r : rows) errors += !r.m->error.empty();
  if (errors) md << "**" << errors << " benchmark" << (errors == 1 ? "" : "s") << " reported an error** (rows marked error above).\n";
  rep.markdown = md.str();
  return rep;
}

void write_report(const Report& r, const std::string& md_path) {
  const size_t slash = md_path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "" : md_path.substr(0, slash + 1);
  for (const auto& [file, chart] : r.charts) plot::write_chart(dir + file, chart);
  write_file_atomic(md_path, r.markdown);
}

}  // namespace miso::report
