// Google Benchmark and eval JSON into Measurements and CostRows (see bench_json.hpp).
#include "report/bench_json.hpp"

#include <cmath>
#include <set>

#include "miso/atomic_file.hpp"
#include "miso/error.hpp"

namespace miso::report {

using nlohmann::json;

int64_t Measurement::arg(const std::string& key, int64_t fallback) const {
  for (const auto& [k, v] : args)
    if (k == key) return v;
  return fallback;
}

std::string Measurement::args_text(const std::vector<std::string>& skip) const {
  std::string s;
  for (const auto& [k, v] : args) {
    bool skipped = false;
    for (const auto& x : skip) skipped = skipped || x == k;
    if (skipped) continue;
    s += (s.empty() ? "" : " ") + k + "=" + std::to_string(v);
  }
  return s;
}

const Measurement* BenchFile::find(const std::string& name) const {
  for (const auto& m : runs)
    if (m.name == name) return &m;
  return nullptr;
}

namespace {

bool is_integer(const std::string& s) {
  if (s.empty()) return false;
  for (size_t i = s[0] == '-' ? 1 : 0; i < s.size(); ++i)
    if (s[i] < '0' || s[i] > '9') return false;
  return s != "-";
}

double unit_ns(const std::string& unit, const std::string& where) {
  if (unit == "ns") return 1;
  if (unit == "us") return 1e3;
  if (unit == "ms") return 1e6;
  if (unit == "s") return 1e9;
  throw Error(where + ": unknown time_unit '" + unit + "' (expected ns, us, ms or s)");
}

// Fields of a benchmark entry that are not counters.
const std::set<std::string>& structural_fields() {
  static const std::set<std::string> f{"name", "family_index", "per_family_instance_index", "run_name", "run_type",
                                       "repetitions", "repetition_index", "threads", "iterations", "real_time",
                                       "cpu_time", "time_unit", "label", "aggregate_name", "aggregate_unit",
                                       "error_occurred", "error_message"};
  return f;
}

double number(const json& e, const char* key, const std::string& where) {
  MISO_CHECK(e.contains(key) && e[key].is_number(), where, ": field '", key, "' is missing or not a number");
  const double v = e[key].get<double>();
  MISO_CHECK(std::isfinite(v), where, ": field '", key, "' is not finite");
  return v;
}

std::string text(const json& e, const char* key, const std::string& where) {
  MISO_CHECK(e.contains(key) && e[key].is_string(), where, ": field '", key, "' is missing or not a string");
  return e[key].get<std::string>();
}

// One entry of "benchmarks": times in ns and its counters.
struct Entry {
  double real_ns = 0, cpu_ns = 0;
  std::map<std::string, double> counters;
};

Entry read_entry(const json& e, const std::string& where) {
  const double u = unit_ns(e.contains("time_unit") ? text(e, "time_unit", where) : "ns", where);
  Entry r{number(e, "real_time", where) * u, number(e, "cpu_time", where) * u, {}};
  for (const auto& [k, v] : e.items())
    if (!structural_fields().count(k) && v.is_number()) r.counters[k] = v.get<double>();
  return r;
}

struct Group {
  std::string name;
  std::vector<Entry> iterations;
  std::map<std::string, Entry> aggregates;
  int declared_repetitions = 0;
  std::string label, error;
};

}  // namespace

void parse_name(const std::string& name, Measurement& m) {
  static const std::set<std::string> options{"min_time", "min_warmup_time", "iterations", "repeats", "threads"};
  m.args.clear();
  size_t a = 0;
  int index = 0;
  bool first = true;
  while (a <= name.size()) {
    const size_t b = name.find('/', a);
    const std::string part = name.substr(a, b == std::string::npos ? std::string::npos : b - a);
    if (first) {
      const std::string family = part.rfind("BM_", 0) == 0 ? part.substr(3) : "";
      const size_t us = family.find('_');
      m.backend = us == std::string::npos ? "" : family.substr(0, us);
      m.op = us == std::string::npos ? part : family.substr(us + 1);
      first = false;
    } else if (is_integer(part)) {
      m.args.emplace_back("arg" + std::to_string(index++), std::stoll(part));
    } else if (const size_t c = part.find(':'); c != std::string::npos) {
      const std::string key = part.substr(0, c), value = part.substr(c + 1);
      if (!options.count(key) && is_integer(value)) {
        m.args.emplace_back(key, std::stoll(value));
        ++index;
      }
    }  // real_time, manual_time, process_time: how it was timed, not an argument
    if (b == std::string::npos) break;
    a = b + 1;
  }
}

BenchFile parse_bench_json(const json& doc, const std::string& where) {
  MISO_CHECK(doc.is_object() && doc.contains("benchmarks") && doc["benchmarks"].is_array(), where,
             ": not a Google Benchmark JSON file (no \"benchmarks\" array)");
  BenchFile f;
  f.path = where;
  f.context = doc.contains("context") && doc["context"].is_object() ? doc["context"] : json::object();
  std::vector<Group> groups;
  auto group_of = [&](const std::string& name) -> Group& {
    for (auto& g : groups)
      if (g.name == name) return g;
    groups.push_back(Group{name, {}, {}, 0, {}, {}});
    return groups.back();
  };
  const auto& list = doc["benchmarks"];
  for (size_t i = 0; i < list.size(); ++i) {
    const json& e = list[i];
    const std::string at = where + ": benchmarks[" + std::to_string(i) + "]";
    MISO_CHECK(e.is_object(), at, " is not an object");
    const std::string name = e.contains("run_name") ? text(e, "run_name", at) : text(e, "name", at);
    Group& g = group_of(name);
    if (e.contains("label") && e["label"].is_string()) g.label = e["label"].get<std::string>();
    if (e.contains("repetitions") && e["repetitions"].is_number_integer()) g.declared_repetitions = e["repetitions"].get<int>();
    if (e.value("error_occurred", false)) {
      g.error = e.value("error_message", std::string("error"));
      continue;
    }
    const std::string type = e.value("run_type", std::string("iteration"));
    if (type == "aggregate") {
      const std::string agg = text(e, "aggregate_name", at);
      if (agg == "mean" || agg == "median" || agg == "stddev") g.aggregates[agg] = read_entry(e, at);
    } else {
      g.iterations.push_back(read_entry(e, at));
    }
  }
  for (const Group& g : groups) {
    Measurement m;
    m.name = g.name;
    parse_name(g.name, m);
    m.label = g.label;
    m.error = g.error;
    if (!g.error.empty() && g.iterations.empty() && g.aggregates.empty()) {
      f.runs.push_back(m);
      continue;
    }
    if (g.aggregates.count("mean")) {
      const Entry& mean = g.aggregates.at("mean");
      m.time_ns = mean.real_ns;
      m.cpu_ns = mean.cpu_ns;
      m.counters = mean.counters;
      m.runs = g.iterations.empty() ? std::max(g.declared_repetitions, 1) : static_cast<int>(g.iterations.size());
      if (g.aggregates.count("stddev") && m.runs >= 2) m.stddev_ns = g.aggregates.at("stddev").real_ns;
    } else {
      MISO_CHECK(!g.iterations.empty(), where, ": benchmark '", g.name, "' has aggregates but no mean");
      const double n = static_cast<double>(g.iterations.size());
      for (const Entry& e : g.iterations) {
        m.time_ns += e.real_ns / n;
        m.cpu_ns += e.cpu_ns / n;
        for (const auto& [k, v] : e.counters) m.counters[k] += v / n;
      }
      m.runs = static_cast<int>(g.iterations.size());
      if (m.runs >= 2) {
        double ss = 0;
        for (const Entry& e : g.iterations) ss += (e.real_ns - m.time_ns) * (e.real_ns - m.time_ns);
        m.stddev_ns = std::sqrt(ss / (n - 1));
      }
    }
    f.runs.push_back(m);
  }
  return f;
}

EvalFile parse_eval_json(const json& doc, const std::string& where) {
  EvalFile f;
  f.path = where;
  std::vector<json> reports;
  if (doc.is_object() && doc.contains("sweep")) {
    MISO_CHECK(doc["sweep"].is_array() && !doc["sweep"].empty(), where, ": \"sweep\" is not a non-empty array");
    for (const auto& r : doc["sweep"]) reports.push_back(r);
  } else {
    reports.push_back(doc);
  }
  for (size_t i = 0; i < reports.size(); ++i) {
    const json& r = reports[i];
    const std::string at = reports.size() > 1 ? where + ": sweep[" + std::to_string(i) + "]" : where;
    MISO_CHECK(r.is_object() && r.contains("rows") && r["rows"].is_array(), at, ": not a miso eval report (no \"rows\" array)");
    const std::string task = text(r, "task", at);
    MISO_CHECK(f.task.empty() || f.task == task, at, ": task '", task, "' differs from the file's first report ('", f.task, "')");
    f.task = task;
    f.setting = r.value("setting", std::string());
    f.mode = r.value("mode", std::string());
    f.optimizer = r.value("optimizer", std::string());
    if (r.contains("episodes")) f.episodes = static_cast<int>(number(r, "episodes", at));
    if (r.contains("first_seed")) f.first_seed = static_cast<long long>(number(r, "first_seed", at));
    const int K = static_cast<int>(number(r, "K", at));
    for (size_t j = 0; j < r["rows"].size(); ++j) {
      const json& row = r["rows"][j];
      const std::string rat = at + ": rows[" + std::to_string(j) + "]";
      CostRow c;
      c.method = text(row, "method", rat);
      c.K = K;
      c.mean = number(row, "mean", rat);
      c.se = number(row, "se", rat);
      c.n = static_cast<int>(number(row, "n", rat));
      if (row.contains("K")) c.candidates = static_cast<int>(number(row, "K", rat));
      if (row.contains("share_not_worse_than_warm_start"))
        c.share_not_worse = number(row, "share_not_worse_than_warm_start", rat);
      if (row.contains("values")) {
        const json& v = row["values"];
        MISO_CHECK(v.is_array() && v.size() == static_cast<size_t>(c.n), rat, ": \"values\" is not an array of n = ", c.n,
                   " numbers");
        c.values.reserve(v.size());
        for (size_t k = 0; k < v.size(); ++k) {
          MISO_CHECK(v[k].is_number() && std::isfinite(v[k].get<double>()), rat, ": values[", k, "] is not a finite number");
          c.values.push_back(v[k].get<double>());
        }
      }
      f.rows.push_back(c);
    }
  }
  return f;
}

InputFile read_input(const std::string& path) {
  const std::string bytes = read_file(path);  // names the path when missing or unreadable
  json doc;
  try {
    doc = json::parse(bytes);
  } catch (const json::exception& e) {
    throw Error(path + ": not valid JSON (" + e.what() + ")");
  }
  InputFile in;
  if (doc.is_object() && doc.contains("benchmarks")) {
    in.is_bench = true;
    in.bench = parse_bench_json(doc, path);
  } else if (doc.is_object() && (doc.contains("rows") || doc.contains("sweep"))) {
    in.eval = parse_eval_json(doc, path);
  } else {
    throw Error(path + ": neither Google Benchmark JSON (\"benchmarks\") nor miso eval JSON (\"rows\" or \"sweep\")");
  }
  return in;
}

BenchFile read_bench_file(const std::string& path) {
  InputFile in = read_input(path);
  MISO_CHECK(in.is_bench, path, ": is an eval report, not Google Benchmark JSON");
  return in.bench;
}

}  // namespace miso::report
